"""MAVLink link: sans-I/O codec, URLs, asyncio UDP transport and the Vehicle handle."""

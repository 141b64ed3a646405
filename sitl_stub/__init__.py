"""sitl_stub: a PX4-style quadrotor over MAVLink/UDP for tests, demos and users without a drone.

Independent of ddpi_mav (it is the vehicle). See ``sitl_stub/README.md``.
"""

from sitl_stub.params import ConfigError, VehicleParams

__all__ = ["ConfigError", "VehicleParams", "StubServer", "StubConfig"]


def __getattr__(name: str):
    if name in ("StubServer", "StubConfig"):
        from sitl_stub import server

        return getattr(server, name)
    raise AttributeError(name)

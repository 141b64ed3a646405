"""ddpi-mav: learn optimal tracking controllers for PX4-style quadrotors from flight data."""

__version__ = "0.1.0"

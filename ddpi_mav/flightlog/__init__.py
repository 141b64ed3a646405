"""Flight logs: MCAP files with JSON messages and JSON Schemas (DESIGN.md §5)."""

from ddpi_mav.flightlog.reader import FlightLog, TopicData, read_flight_log
from ddpi_mav.flightlog.writer import FlightLogWriter, LogWriteError

__all__ = ["FlightLog", "FlightLogWriter", "LogWriteError", "TopicData", "read_flight_log"]

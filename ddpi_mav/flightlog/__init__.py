"""Flight logs: the companion's MCAP files (JSON messages, JSON Schemas; DESIGN.md §5) and PX4's ULogs.

:func:`load_flight_log` reads either (chosen by the file's magic); :func:`load_training_logs` also
pairs each ULog with the MCAP log of the same flight (:mod:`ddpi_mav.flightlog.sources`).
"""

from ddpi_mav.flightlog.reader import FlightLog, TopicData, read_flight_log
from ddpi_mav.flightlog.sources import load_flight_log, load_training_logs
from ddpi_mav.flightlog.writer import FlightLogWriter, LogWriteError

__all__ = ["FlightLog", "FlightLogWriter", "LogWriteError", "TopicData", "load_flight_log", "load_training_logs",
           "read_flight_log"]

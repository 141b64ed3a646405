"""The ``/ddpi/link`` records TelemetryLogger writes, independent of how fast the machine or the flight runs:
one as soon as the autopilot is known, one per period of wall time after it (never early) and a last one at
stop. Real loopback UDP (the fake autopilot of ddpi_mav.link.testpeer) and real MCAP files."""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from ddpi_mav.flightlog import FlightLogWriter, read_flight_log
from ddpi_mav.link.testpeer import FakeAutopilot, PeerConfig
from ddpi_mav.link.vehicle import Vehicle
from ddpi_mav.recorder import LINK_TOPIC, TelemetryLogger

pytestmark = pytest.mark.timeout(60)
NEVER_S = 3600.0  # a period no test lasts: no periodic record at all


async def _log_link(path, period_s: float, *, known_first: bool, until_records: int = 0) -> TelemetryLogger:
    """Log a fake autopilot's link to ``path``; the logger starts once it is identified (``known_first``, like a
    flight) or before it is heard (like ``record``), and stops as soon as it has written ``until_records``."""
    vehicle = Vehicle("udpin://127.0.0.1:0")
    await vehicle.open()
    peer = FakeAutopilot(PeerConfig(gcs=vehicle.local_address))
    try:
        with FlightLogWriter(path) as log:
            if known_first:
                peer.start()
                await vehicle.wait_heartbeat(5.0)
            logger = TelemetryLogger(vehicle, log, link_stats_period_s=period_s).start()
            if not known_first:
                assert logger.link_records == 0  # nothing known of the link yet
                peer.start()
                await vehicle.wait_heartbeat(5.0)
            deadline = time.monotonic() + 30.0  # a bound, not a check
            while logger.link_records < until_records and time.monotonic() < deadline:
                await asyncio.sleep(0.01)
            await logger.stop()
        return logger
    finally:
        peer.stop()
        await vehicle.close()


@pytest.mark.parametrize("known_first", [True, False], ids=["flight", "record"])
def test_a_log_stopped_at_once_has_the_first_and_the_last_record(tmp_path, known_first):
    """The case a fast machine hits: a lockstep flight over in less than one period of wall time."""
    path = tmp_path / "short.mcap"
    logger = asyncio.run(_log_link(path, NEVER_S, known_first=known_first))
    link = read_flight_log(path).topic(LINK_TOPIC)
    assert len(link) == logger.link_records == 2
    assert 0 < link["received"][0] <= link["received"][-1]  # the first one already counts the heartbeat
    assert list(link["vehicle"]) == ["1/1", "1/1"]


def test_periodic_records_are_one_per_period_from_the_first_and_never_early(tmp_path):
    path, period_s = tmp_path / "periodic.mcap", 0.05
    logger = asyncio.run(_log_link(path, period_s, known_first=True, until_records=6))
    link = read_flight_log(path).topic(LINK_TOPIC)
    assert len(link) == logger.link_records >= 7  # the first, at least 5 periodic, the last
    after_first_s = (link.log_time_ns[1:-1] - link.log_time_ns[0]) / 1e9
    k = np.arange(1, len(after_first_s) + 1)
    assert np.all(after_first_s >= k * period_s), after_first_s  # the k-th one at least k periods after the first
    assert np.all(np.diff(link["received"]) >= 0) and link["received"][-1] > link["received"][0]

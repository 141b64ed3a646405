"""CommandSender: ACK matching and retries, with real pymavlink messages passed in memory."""

import asyncio
import time

import pytest

from ddpi_mav.errors import CommandError
from ddpi_mav.link.codec import MavlinkCodec, dialect

ARM = dialect.MAV_CMD_COMPONENT_ARM_DISARM


class _Autopilot:
    """Answers every k-th COMMAND_LONG after `silent` sends, with a given result and source."""

    def __init__(self, silent=0, result=0, src=(1, 1), ack_target=(245, 190)):
        self.codec = MavlinkCodec(1, 1)
        self.silent, self.result, self.src, self.ack_target = silent, result, src, ack_target
        self.seen = []
        self.sender = None

    def send(self, msg):
        self.seen.append((time.monotonic(), msg))
        if len(self.seen) <= self.silent:
            return
        ack = self.codec.mav.command_ack_encode(msg.command, self.result, 0, 0, *self.ack_target)
        asyncio.get_running_loop().call_soon(self.sender.on_ack, ack, self.src)


def _run(autopilot, **kw):
    from ddpi_mav.link.command import CommandSender

    async def main():
        gcs = MavlinkCodec()
        autopilot.sender = CommandSender(gcs.mav, autopilot.send, (245, 190))
        return await autopilot.sender.command_long((1, 1), ARM, (1.0,), **kw)

    return asyncio.run(main())


def test_first_ack_wins():
    ap = _Autopilot()
    assert _run(ap) == 0 and len(ap.seen) == 1
    msg = ap.seen[0][1]
    assert (msg.target_system, msg.target_component, msg.param1) == (1, 1, 1.0)
    assert msg.param7 != msg.param7  # unset params are NaN, as MAVSDK sends to PX4


def test_retries_until_acked_with_increasing_confirmation():
    ap = _Autopilot(silent=2)
    assert _run(ap, timeout_s=0.05) == 0
    assert [m.confirmation for _, m in ap.seen] == [0, 1, 2]
    gaps = [b[0] - a[0] for a, b in zip(ap.seen, ap.seen[1:])]
    assert all(g >= 0.045 for g in gaps), gaps  # a resend only once timeout_s (0.05 s) passed, late when busy


def test_timeout_after_four_sends():
    ap = _Autopilot(silent=99)
    t0 = time.monotonic()
    with pytest.raises(CommandError, match="not acknowledged after 4 sends"):
        _run(ap, timeout_s=0.05)
    assert len(ap.seen) == 4 and time.monotonic() - t0 >= 4 * 0.045  # each send waited its timeout_s


@pytest.mark.parametrize("src, target", [((2, 1), (245, 190)), ((1, 1), (7, 7))])
def test_acks_from_elsewhere_or_for_someone_else_are_ignored(src, target):
    ap = _Autopilot(src=src, ack_target=target)
    with pytest.raises(CommandError):
        _run(ap, timeout_s=0.02)


def test_result_is_returned_not_raised():
    assert _run(_Autopilot(result=dialect.MAV_RESULT_TEMPORARILY_REJECTED)) == 1

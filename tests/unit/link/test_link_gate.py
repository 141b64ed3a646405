"""Gate: which frames are the vehicle's (pure; real pymavlink frames)."""

from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.link.gate import CANDIDATE, DROP, VEHICLE, Gate


def test_gate_drops_echoes_of_our_own_frames_and_frames_of_other_systems():
    gate, rx = Gate(own=(1, 191)), MavlinkCodec()
    ap, us, other = MavlinkCodec(1, 1), MavlinkCodec(1, 191), MavlinkCodec(42, 1)
    hb = lambda c, t: rx.feed_frames(c.encode(c.mav.heartbeat_encode(t, 12 if t == 2 else 8, 0, 0, 3)))[0]  # noqa: E731
    assert gate.accept(hb(ap, 2), ("a", 1), 0.0) == VEHICLE and gate.pinned == (1, 1)
    assert gate.accept(hb(us, 18), ("a", 1), 0.1) == DROP and gate.own_echoes == 1
    assert gate.accept(hb(other, 2), ("b", 2), 0.2) == DROP and gate.foreign_frames == 1
    assert gate.address == ("a", 1) and gate.other_autopilots() == [(42, 1)]


def test_nothing_before_an_autopilot_and_the_wanted_sysid_wins():
    gate, rx = Gate(sysid=1), MavlinkCodec()
    ap, other = MavlinkCodec(1, 1), MavlinkCodec(42, 1)
    att = rx.feed_frames(ap.encode(ap.mav.attitude_encode(1, 0, 0, 0, 0, 0, 0)))[0]
    assert gate.accept(att, ("a", 1), 0.0) == CANDIDATE and gate.pinned is None
    foreign_hb = rx.feed_frames(other.encode(other.mav.heartbeat_encode(2, 12, 0, 0, 3)))[0]
    assert gate.accept(foreign_hb, ("b", 2), 0.1) == CANDIDATE and gate.pinned is None
    own_hb = rx.feed_frames(ap.encode(ap.mav.heartbeat_encode(2, 12, 0, 0, 3)))[0]
    assert gate.accept(own_hb, ("a", 1), 0.2) == VEHICLE and gate.pinned == (1, 1)
    assert gate.autopilots == {(42, 1): 1, (1, 1): 1} and gate.autopilots_warning("u") == ""

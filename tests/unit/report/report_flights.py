"""Synthetic but realistic flight logs for the report tests, written with the real FlightLogWriter.

A flight looks like one from the streamer (INTERFACES §3): 250 Hz ATTITUDE / LOCAL_POSITION_NED
stamped on a 1 ms vehicle clock, 1 Hz HEARTBEAT, 100 Hz ``/ddpi/setpoint`` and ``/ddpi/reference``
(phases prestream -> engage -> climb -> track, ``euler_d_rad``), ``/ddpi/excitation`` and
``/ddpi/event`` ending with a stop reason, plus the ``ddpi`` metadata record. The vehicle's
position and attitude are the reference plus a *known* error, so tests can compute the expected
metrics independently.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ddpi_mav.flightlog import FlightLogWriter
from ddpi_mav.link.codec import MavlinkCodec
from ddpi_mav.samples import SetpointSample

T0_NS = 1_700_000_000_000_000_000
PRESTREAM_S, ENGAGE_S, CLIMB_S = 1.0, 0.5, 2.0


@dataclass(frozen=True)
class FakeFlight:
    """Known error model: ``p = p_ref + pos_scale * e_pos(t)``, ``euler = euler_ref + att_scale * e_att(t)``."""

    duration_s: float = 12.0
    pos_scale: float = 1.0
    att_scale: float = 1.0
    t_start_s: float = 3.0  # vehicle boot time when streaming starts
    rate_hz: float = 100.0
    inner: str = "torque"
    command: str = "fly"
    yaw0_rad: float = 3.1  # near +pi: the yaw crosses the wrap
    gap_s: tuple[float, float] | None = None  # (start, end) in track time: no telemetry there

    @property
    def t_track0_s(self) -> float:
        return self.t_start_s + PRESTREAM_S + ENGAGE_S + CLIMB_S

    def reference(self, t_track):
        """Spiral reference (NED) and Euler reference at track time(s)."""
        t = np.asarray(t_track, float)
        p = np.stack([2 * np.sin(0.5 * t), 2 * np.cos(0.5 * t), -2.5 - 0.8 * t], axis=-1)
        e = np.stack([0.05 * np.sin(t), -0.04 * np.cos(0.7 * t), self.yaw0_rad + 0.02 * t], axis=-1)
        return p, wrap_euler(e)

    def e_pos(self, t_track):
        t = np.asarray(t_track, float)
        return self.pos_scale * np.stack(
            [0.3 * np.exp(-t / 1.2) + 0.01 * np.sin(2 * t), 0.005 + 0.0 * t, -0.004 * np.cos(t)], axis=-1)

    def e_att(self, t_track):
        t = np.asarray(t_track, float)
        return self.att_scale * np.stack([0.1 * np.exp(-t), 0.002 * np.sin(3 * t), 0.01 + 0.0 * t], axis=-1)

    def truth(self, t_boot):
        """True position and Euler angles at vehicle times (hold before tracking; climb is ignored)."""
        t = np.asarray(t_boot, float) - self.t_track0_s
        tc = np.maximum(t, 0.0)
        p_ref, e_ref = self.reference(tc)
        return p_ref + self.e_pos(tc), wrap_euler(e_ref + self.e_att(tc))


def wrap_euler(e):
    """Euler angles as an autopilot reports them: each in [-pi, pi)."""
    return (np.asarray(e, float) + np.pi) % (2 * np.pi) - np.pi


def write_flight(path: str | Path, flight: FakeFlight = FakeFlight(), *, with_reference: bool = True) -> Path:
    """Write one fake flight; ``with_reference=False`` gives a ``record``-style telemetry-only log."""
    path = Path(path)
    ap, gcs = MavlinkCodec(1, 1), MavlinkCodec()
    end_s = flight.t_track0_s + flight.duration_s
    meta = {"connection": "udpin://127.0.0.1:14540", "vehicle": {"sysid": 1, "compid": 1},
            "command": flight.command, "inner": {"mode": flight.inner},
            "stream": {"rate_hz": flight.rate_hz}, "trajectory": {"reference": {"name": "spiral"}}}
    if not with_reference:
        meta = {"connection": "udpin://127.0.0.1:14540", "command": "record"}
    with FlightLogWriter(path, metadata=meta) as log:
        for ms in range(int(flight.t_start_s * 1000), int(end_s * 1000) + 1, 4):
            t = ms * 1e-3
            if flight.gap_s and flight.gap_s[0] <= t - flight.t_track0_s < flight.gap_s[1]:
                continue
            p, e = flight.truth(t)
            recv = T0_NS + int(t * 1e9)
            for frame in (ap.mav.attitude_encode(ms, *e, 0.01, 0.02, 0.03),
                          ap.mav.local_position_ned_encode(ms, *p, 0.1, 0.2, -0.8)):
                for msg in gcs.feed(ap.encode(frame)):
                    log.write_mavlink(msg, recv)
            if ms % 1000 == 0:
                for msg in gcs.feed(ap.encode(ap.mav.heartbeat_encode(2, 12, 129, 6 << 16, 4))):
                    log.write_mavlink(msg, recv, t_boot_s=t)
        if with_reference:
            _write_stream(log, flight, end_s)
    return path


def _write_stream(log: FlightLogWriter, flight: FakeFlight, end_s: float) -> None:
    period_ms = int(round(1000 / flight.rate_hz))
    phases = [("prestream", flight.t_start_s), ("engage", flight.t_start_s + PRESTREAM_S),
              ("climb", flight.t_start_s + PRESTREAM_S + ENGAGE_S), ("track", flight.t_track0_s)]
    log.write_event(flight.t_start_s, "start", log_time_ns=T0_NS + int(flight.t_start_s * 1e9))
    current = None
    for ms in range(int(flight.t_start_s * 1000), int(end_s * 1000), period_ms):
        t = ms * 1e-3
        phase = [name for name, t0 in phases if t >= t0 - 1e-9][-1]
        now = T0_NS + int(t * 1e9) + 200_000
        if phase != current:
            current = phase
            log.write_event(t, phase, log_time_ns=now)
        t_track = t - flight.t_track0_s
        p_ref, e_ref = flight.reference(max(t_track, 0.0))
        if flight.gap_s and flight.gap_s[0] <= t_track < flight.gap_s[1]:
            continue
        sp = SetpointSample(t, now, "actuator" if flight.inner == "torque" else "attitude",
                            None if flight.inner == "torque" else (1.0, 0.0, 0.0, 0.0), 0.5,
                            (0.01, -0.02, 0.0) if flight.inner == "torque" else None)
        log.write_setpoint(sp)
        log.write("/ddpi/reference", {
            "t_boot_s": t, "t_send_ns": now, "phase": phase, "t_ref_s": t_track if phase == "track" else None,
            "p_ned_m": p_ref, "v_ned_m_s": [0.0, 0.0, -0.8], "a_ned_m_s2": [0.0, 0.0, 0.0],
            "yaw_d_rad": float(e_ref[2]), "euler_d_rad": e_ref, "euler_rate_d_rad_s": [0.0, 0.0, 0.02]}, now)
        if phase == "track":
            log.write("/ddpi/excitation", {"t_boot_s": t, "loop": "position", "value": [0.01, 0.0, 0.0]}, now)
    log.write_event(end_s, "stop", stop_reason="DURATION_ELAPSED", log_time_ns=T0_NS + int(end_s * 1e9) + 1)


def expected_position_stats(flight: FakeFlight, settle_s: float = 5.0) -> tuple[np.ndarray, float, float]:
    """Independent answer: per-axis RMS, RMS of the norm and max norm of the known error at the reference times."""
    t = np.arange(0.0, flight.duration_s, 1.0 / flight.rate_hz)
    t = t[(t >= settle_s - 1e-9) & (t + flight.t_track0_s < flight.t_track0_s + flight.duration_s - 1e-9)]
    e = flight.e_pos(t)
    norm = np.linalg.norm(e, axis=1)
    return np.sqrt(np.mean(e**2, axis=0)), float(np.sqrt(np.mean(norm**2))), float(norm.max())


def write_laws(path: str | Path, iterations: tuple[int, int] = (4, 8)) -> Path:
    """A minimal valid laws file (linear actors, quadratic critics) with convergence histories."""
    from ddpi_mav.learn.laws import ControlLaw, ControlLaws

    def law(loop: str, n_iter: int) -> ControlLaw:
        n2 = 12
        actor = np.eye(n2, dtype=np.int64)
        critic = np.array([np.eye(n2, dtype=np.int64)[i] + np.eye(n2, dtype=np.int64)[j]
                           for i in range(n2) for j in range(i, n2)])
        W = np.zeros((n2, 3))
        for k in range(3):
            W[2 * k, k], W[2 * k + 1, k] = -3.0, -2.5
        conv = tuple({"iteration": i + 1, "weight_change": float("inf") if i == 0 else 10.0 ** (-2 * i),
                      "residual": 1e-3 * 0.5**i} for i in range(n_iter))
        names = tuple(f"e{i}" for i in range(6)) + tuple(f"d{i}" for i in range(6))
        return ControlLaw(loop, names, ("-",) * 12, ("u1", "u2", "u3"), ("-",) * 3, actor, W, critic,
                          np.ones(critic.shape[0]), 100 * np.eye(6), np.eye(3), 0.01,
                          hover_thrust=0.5 if loop == "position" else None, iterations=n_iter, converged=True,
                          convergence=conv, diagnostics={"rank": 10, "unknowns": 10, "condition": 1e3})

    laws = ControlLaws(law("position", iterations[0]), law("attitude", iterations[1]), meta={"note": "test"})
    return laws.save(path)


def read_json(path: str | Path) -> dict:
    return json.loads(Path(path).read_text())

"""The inputs that acted on the vehicle, from a flight log: thrust (and torques) as applied (vehicle clock, s).

The autopilot's echoes of the applied set-points place each input at the time it took effect; sparse
echoes only give the latency (:func:`applied_inputs`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.errors import LogFormatError
from ddpi_mav.flightlog import FlightLog

FloatArray = NDArray[np.float64]
#: echoes count as "one per applied set-point" when at least this fraction of the set-points has one
ECHO_FRACTION = 0.5
#: an echo is matched to a set-point sent at most this long before it (vehicle s)
MAX_ECHO_LATENCY_S = 0.2


@dataclass(frozen=True)
class Inputs:
    """An applied (piecewise-constant) input: ``values[j]`` acts from ``t_s[j]`` on; ``source`` says how known."""

    t_s: FloatArray
    values: FloatArray
    source: str  # "echo" (the autopilot's echo of the applied set-point) or "setpoint" (send time)
    q_wxyz: FloatArray | None = None  # the attitude set-point held with each value (autopilot inner loop)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


def held(t_src: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """Zero-order hold of ``values[j]`` (acting from ``t_src[j]`` on) at the times ``t``; zero before the first."""
    j = np.searchsorted(t_src, t, side="right") - 1
    out = values[np.clip(j, 0, len(values) - 1)].astype(float)
    out[j < 0] = 0.0
    return out


def applied_inputs(log: FlightLog) -> tuple[Inputs, Inputs | None, list[str]]:
    """Thrust (and torques) as applied: the autopilot's echoes when it sends one per applied set-point.

    Sparse echoes (e.g. PX4's default 10 Hz ATTITUDE_TARGET) only give the latency: the set-points
    are then placed at their vehicle time plus the median echo latency; with no echo at all, at
    their vehicle time.
    """
    sp = log.topics.get("/ddpi/setpoint")
    if sp is None or len(sp) < 2:
        raise LogFormatError(f"{log.path}: no set-points in the log (/ddpi/setpoint is missing or empty)")
    actuator = bool(np.any(np.asarray(sp["kind"], object) == "actuator"))
    k = np.asarray(sp["kind"], object) == ("actuator" if actuator else "attitude")
    if np.count_nonzero(k) < 2:
        raise LogFormatError(f"{log.path}: no attitude or actuator set-points (position targets only: the autopilot "
                             f"closed the loops, e.g. `fly --policy autopilot`), nothing to train from")
    t_sp, thr = np.asarray(sp["t_boot_s"], float)[k], np.asarray(sp["thrust"], float)[k]
    tq = np.asarray(sp["torque"], float)[k] if actuator else None
    q_sp = None if actuator or "q_wxyz" not in sp else np.asarray(sp["q_wxyz"], float)[k]
    name = "ACTUATOR_CONTROL_TARGET" if actuator else "ATTITUDE_TARGET"
    echo = log.topics.get("/vehicle/actuator_control_target" if actuator else "/vehicle/attitude_target")
    if echo is None or len(echo) < 2:
        return _inputs(t_sp, thr, tq, "setpoint", q_sp) + ([f"no {name} echo: inputs placed at their set-point times"],)
    t_e = np.asarray(echo["t_boot_s"], float)
    c = np.asarray(echo["controls"], float) if actuator else None
    thr_e = c[:, 3] if actuator else np.asarray(echo["thrust"], float)
    during = int(np.sum((t_e >= t_sp[0]) & (t_e <= t_sp[-1] + 0.1)))
    if during >= ECHO_FRACTION * len(t_sp):
        q_e = None if actuator or "q" not in echo else np.asarray(echo["q"], float)
        return _inputs(t_e, thr_e, c[:, 0:3] if actuator else None, "echo", q_e) + ([],)
    latency, matched = _echo_latency(t_sp, thr, t_e, thr_e)
    note = (f"{name} echoes are sparse ({during} for {len(t_sp)} set-points): inputs placed at their set-point "
            f"times + {latency * 1000:.1f} ms (median echo latency of {matched} matches)")
    return _inputs(t_sp + latency, thr, tq, "setpoint+latency", q_sp) + ([note],)


def _inputs(t: FloatArray, thrust: FloatArray, torque: FloatArray | None, source: str,
            q: FloatArray | None = None) -> tuple[Inputs, Inputs | None]:
    return Inputs(t, thrust[:, None], source, q), None if torque is None else Inputs(t, torque, source)


def _echo_latency(t_sp: FloatArray, thr: FloatArray, t_e: FloatArray, thr_e: FloatArray) -> tuple[float, int]:
    """Median delay from a set-point to its echo, matching echoes to the latest earlier set-point of equal thrust."""
    delays = []
    for te, th in zip(t_e, thr_e):
        i = int(np.searchsorted(t_sp, te, side="right"))
        lo = int(np.searchsorted(t_sp, te - MAX_ECHO_LATENCY_S, side="left"))
        same = np.flatnonzero(np.abs(thr[lo:i] - th) <= 1e-6 * max(abs(th), 1.0))
        if same.size:
            delays.append(te - t_sp[lo + same[-1]])
    return (float(np.median(delays)), len(delays)) if delays else (0.0, 0)

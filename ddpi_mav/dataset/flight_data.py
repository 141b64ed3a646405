"""A flight log -> :class:`FlightData`: what the loops need from it, as arrays on the vehicle clock (s).

Attitude, local position, the reference, the applied inputs (:mod:`ddpi_mav.dataset.applied_inputs`), the
tracking segments (:mod:`ddpi_mav.dataset.segments`), the logged exploration and the behaviour policy the
log was collected with (:func:`initial_gains`: the admissible initial policy of policy iteration).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ddpi_mav.dataset.applied_inputs import Inputs, applied_inputs
from ddpi_mav.dataset.segments import MAV_AUTOPILOT_INVALID, tracking_segments
from ddpi_mav.errors import DataError, LogFormatError
from ddpi_mav.flightlog import FlightLog
from ddpi_mav.flightlog.schema import EXCITATION_TOPIC

FloatArray = NDArray[np.float64]
#: MAV_TYPE of the multicopters whose loops these are (quad, hexa, octo, tri, dodeca)
MULTICOPTER_TYPES = {2: "quadrotor", 13: "hexarotor", 14: "octorotor", 15: "tricopter", 29: "dodecarotor"}


@dataclass(frozen=True)
class FlightData:
    """What the loops need from one log, as arrays on the vehicle clock (s).

    ``segments``: (t_start, t_end) intervals in OFFBOARD and in the tracking phase. ``thrust`` and
    ``torque`` are the applied inputs (``torque`` None when the log has none: autopilot inner mode).
    """

    source: str
    digest: str
    vehicle_type: str
    t_att_s: FloatArray
    euler_rad: FloatArray
    omega_frd_rad_s: FloatArray
    t_pos_s: FloatArray
    p_ned_m: FloatArray
    v_ned_m_s: FloatArray
    thrust: Inputs
    torque: Inputs | None
    t_ref_s: FloatArray
    ref_p_ned_m: FloatArray
    ref_v_ned_m_s: FloatArray
    ref_a_ned_m_s2: FloatArray
    ref_euler_rad: FloatArray
    ref_euler_rate_rad_s: FloatArray
    segments: tuple[tuple[float, float], ...]
    inner: str | None = None
    behaviour: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    exploration: Inputs | None = None  # the position loop's logged exploration signal (NED, m/s^2), if any

    def describe(self) -> dict[str, Any]:
        """Summary for the laws file (``logs`` entries)."""
        return {"path": self.source, "sha256": self.digest, "vehicle_type": self.vehicle_type, "inner": self.inner,
                "segments_s": [[round(a, 6), round(b, 6)] for a, b in self.segments],
                "tracked_s": round(sum(b - a for a, b in self.segments), 3),
                "thrust_source": self.thrust.source, "torque_source": None if self.torque is None else self.torque.source,
                "notes": list(self.notes)}


# -- log -> FlightData ----------------------------------------------------------------------------------
def flight_data(log: FlightLog, allow_truncated: bool = False) -> FlightData:
    """Extract a :class:`FlightData`; LogFormatError for a truncated log, another vehicle type or missing topics."""
    name = str(log.path)
    if log.truncated and not allow_truncated:
        raise LogFormatError(f"{name}: the log is truncated ({log.dropped_bytes} bytes after the last complete "
                             "record; the recording did not finish); refusing to train on it")
    vtype = _vehicle_type(log)
    att, pos = log.topic("/vehicle/attitude"), log.topic("/vehicle/local_position")
    t_att, t_pos = _times(att, name), _times(pos, name)
    meta = log.metadata.get("ddpi", {})
    thrust, torque, notes = applied_inputs(log)
    ref = log.topic("/ddpi/reference")
    t_ref = _times(ref, name)
    segments = tracking_segments(log, t_att, t_ref, ref)
    return FlightData(
        source=name, digest=log.digest, vehicle_type=vtype,
        t_att_s=t_att, euler_rad=_stack(att, ("roll", "pitch", "yaw")),
        omega_frd_rad_s=_stack(att, ("rollspeed", "pitchspeed", "yawspeed")),
        t_pos_s=t_pos, p_ned_m=_stack(pos, ("x", "y", "z")), v_ned_m_s=_stack(pos, ("vx", "vy", "vz")),
        thrust=thrust, torque=torque, t_ref_s=t_ref,
        ref_p_ned_m=_vector(ref, "p_ned_m", 3), ref_v_ned_m_s=_vector(ref, "v_ned_m_s", 3),
        ref_a_ned_m_s2=_vector(ref, "a_ned_m_s2", 3), ref_euler_rad=_vector(ref, "euler_d_rad", 3),
        ref_euler_rate_rad_s=_vector(ref, "euler_rate_d_rad_s", 3), segments=segments,
        inner=_json(meta.get("inner")).get("mode"), behaviour=_json(meta.get("behaviour")), notes=tuple(notes),
        exploration=_exploration(log),
    )


def _exploration(log: FlightLog) -> Inputs | None:
    """The position loop's exploration (``/ddpi/excitation``, vehicle clock), None when the log has none."""
    td = log.topics.get(EXCITATION_TOPIC)
    if td is None or len(td.fields.get("t_boot_s", ())) == 0:
        return None
    keep = np.asarray(td.fields["loop"]) == "position"
    t = np.asarray(td.fields["t_boot_s"], float)[keep]
    values = np.asarray(td.fields["value"], float)[keep]
    ok = np.isfinite(t) & np.all(np.isfinite(values), axis=1) if values.ndim == 2 and values.shape[1:] == (3,) else None
    if ok is None or not np.any(ok):
        return None
    t, values = t[ok], values[ok]
    order = np.argsort(t, kind="stable")
    return Inputs(t[order], values[order], "excitation")


def _json(text: str | None) -> dict:
    try:
        value = json.loads(text) if text else {}
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


def _vehicle_type(log: FlightLog) -> str:
    hb = log.topic("/vehicle/heartbeat")
    autopilot = np.asarray(hb["autopilot"], float)
    types = np.asarray(hb["type"], float)[autopilot != MAV_AUTOPILOT_INVALID]
    if types.size == 0:
        raise LogFormatError(f"{log.path}: no autopilot heartbeat in the log; cannot tell the vehicle type")
    kinds = {int(t) for t in types}
    bad = sorted(k for k in kinds if k not in MULTICOPTER_TYPES)
    if bad:
        raise LogFormatError(f"{log.path}: the log is from a vehicle of MAV_TYPE {bad[0]}, not a multicopter "
                             f"(the position/attitude loops are those of a quadrotor, MAV_TYPE 2)")
    return MULTICOPTER_TYPES[min(kinds)]


def _times(td: Any, name: str) -> FloatArray:
    t = np.asarray(td["t_boot_s"], float)
    if len(t) < 2 or not np.all(np.isfinite(t)):
        raise LogFormatError(f"{name}: topic {td.name} has {len(t)} samples or samples without vehicle time")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise LogFormatError(f"{name}: vehicle time of {td.name} does not increase at sample {k} "
                             f"({t[k - 1]:.6f} then {t[k]:.6f} s)")
    return t


def _stack(td: Any, names: tuple[str, ...]) -> FloatArray:
    return np.stack([np.asarray(td[n], float) for n in names], axis=-1)


def _vector(td: Any, name: str, n: int) -> FloatArray:
    if name not in td:
        return np.full((len(td), n), np.nan)
    a = np.asarray(td[name], float)
    return a.reshape(len(td), -1)[:, :n]


def behaviour_gains(loop: str, behaviour: dict) -> tuple[FloatArray, FloatArray] | None:
    """(kp, kd) per axis of the logged PD behaviour policy of ``loop`` (None when the log does not say)."""
    pol = behaviour.get("policy", {}) if isinstance(behaviour, dict) else {}
    part = pol.get(loop) if isinstance(pol, dict) else None
    try:
        if loop == "position":
            return np.full(3, float(part["kp_1_s2"])), np.full(3, float(part["kd_1_s"]))
        return np.asarray(part["kp"], float).reshape(3), np.asarray(part["kd"], float).reshape(3)
    except (KeyError, TypeError, ValueError):
        return None


def initial_gains(loop: str, data: list[FlightData]) -> tuple[FloatArray, FloatArray]:
    """PD gains of the behaviour policy (the admissible initial policy); DataError if no log says."""
    for d in data:
        gains = behaviour_gains(loop, d.behaviour)
        if gains is not None:
            return gains
    raise DataError(f"no behaviour-policy gains in the logs' metadata (the initial policy of the {loop} loop)")


def log_refs(data: list[FlightData]) -> list[dict]:
    """Path and SHA-256 of each log (what a law records of the logs it was learned from)."""
    return [{"path": d.source, "sha256": d.digest} for d in data]

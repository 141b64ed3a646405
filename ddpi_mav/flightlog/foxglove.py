"""Foxglove well-known schemas and message builders (pure): the 3D, map and log panels' topics.

Schemas follow Foxglove's published JSON Schemas (github.com/foxglove/schemas,
``schemas/jsonschema/*.json``) field for field; a schema is recognised by its name
(``foxglove.PoseInFrame`` ...) with encoding ``jsonschema``. Frames (docs/foxglove.md):

* ``world``: z-up ENU root (x east, y north, z up), what Foxglove's 3D view draws upright;
* ``ned``: the vehicle's local NED frame (MAVLink LOCAL_POSITION_NED), fixed under ``world``;
* ``base_link_frd``: the body frame FRD, its pose in ``ned`` is the vehicle's position and
  attitude quaternion (body FRD -> NED, as MAVLink carries it);
* ``base_link``: the body frame FLU (ROS REP 103), fixed under ``base_link_frd``.

Timestamps are ``{"sec", "nsec"}`` of the message's host log time (ns since the Unix epoch),
so that Foxglove's timeline, transform look-ups and plots agree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

WORLD_FRAME = "world"
NED_FRAME = "ned"
BODY_FRD_FRAME = "base_link_frd"
BODY_FLU_FRAME = "base_link"

_H = math.sqrt(0.5)
#: fixed rotations as Foxglove quaternions {x, y, z, w}: NED axes in ENU, and FLU axes in FRD
NED_IN_WORLD = {"x": _H, "y": _H, "z": 0.0, "w": 0.0}  # 180 deg about (1, 1, 0)/sqrt(2)
FLU_IN_FRD = {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}  # 180 deg about x
_ZERO = {"x": 0.0, "y": 0.0, "z": 0.0}

LOG_LEVELS = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}
#: MAVLink MAV_SEVERITY (0 EMERGENCY ... 7 DEBUG) -> foxglove.LogLevel
SEVERITY_LEVEL = (5, 5, 5, 4, 3, 2, 2, 1)


# -- schemas (the published definitions' structure; descriptions shortened) --------------------
def _time(description: str) -> dict[str, Any]:
    return {"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}, "description": description}


def _xyz(title: str, description: str, keys: str) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object",
            "properties": {k: {"type": "number", "description": f"{k} value"} for k in keys}}


def _pose(description: str) -> dict[str, Any]:
    return {"title": "foxglove.Pose", "description": description, "type": "object", "properties": {
        "position": _xyz("foxglove.Vector3", "Point denoting position in 3D space", "xyz"),
        "orientation": _xyz("foxglove.Quaternion", "Quaternion denoting orientation in 3D space", "xyzw")}}


def _enum(title: str, description: str, names: Sequence[str]) -> dict[str, Any]:
    return {"title": title, "description": description,
            "oneOf": [{"title": n, "const": i} for i, n in enumerate(names)]}


def _schema(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object", "properties": properties}


_FRAME = {"type": "string", "description": "Frame of reference for pose position and orientation"}

SCHEMAS: dict[str, dict[str, Any]] = {s["title"]: s for s in (
    _schema("foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space", {
        "timestamp": _time("Timestamp of pose"), "frame_id": _FRAME, "pose": _pose("Pose in 3D space")}),
    _schema("foxglove.PosesInFrame", "An array of timestamped poses for an object or reference frame in 3D space", {
        "timestamp": _time("Timestamp of pose"), "frame_id": _FRAME,
        "poses": {"type": "array", "items": _pose("A position and orientation for an object or reference frame"),
                  "description": "Poses in 3D space"}}),
    _schema("foxglove.FrameTransforms", "An array of FrameTransform messages", {
        "transforms": {"type": "array", "description": "Array of transforms", "items": {
            "title": "foxglove.FrameTransform", "description": "A transform between two reference frames in 3D space",
            "type": "object", "properties": {
                "timestamp": _time("Timestamp of transform"),
                "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
                "child_frame_id": {"type": "string", "description": "Name of the child frame"},
                "translation": _xyz("foxglove.Vector3", "Translation component of the transform", "xyz"),
                "rotation": _xyz("foxglove.Quaternion", "Rotation component of the transform", "xyzw")}}}}),
    _schema("foxglove.LocationFix", "A navigation satellite fix for any Global Navigation Satellite System", {
        "frame_id": {"type": "string", "description": "Frame for the sensor"},
        "timestamp": _time("Timestamp of the message"),
        "latitude": {"type": "number", "description": "Latitude in degrees"},
        "longitude": {"type": "number", "description": "Longitude in degrees"},
        "altitude": {"type": "number", "description": "Altitude in meters"},
        "position_covariance": {"type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9,
                                "description": "Position covariance (m^2), ENU, row-major"},
        "position_covariance_type": _enum("foxglove.PositionCovarianceType", "Type of the covariance",
                                          ("UNKNOWN", "APPROXIMATED", "DIAGONAL_KNOWN", "KNOWN"))}),
    _schema("foxglove.Log", "A log message", {
        "timestamp": _time("Timestamp of log message"),
        "level": _enum("foxglove.LogLevel", "Log level", tuple(LOG_LEVELS)),
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"}}),
)}


# -- messages ------------------------------------------------------------------------------------
def ftime(t_ns: int) -> dict[str, int]:
    """Foxglove time ``{"sec", "nsec"}`` of ``t_ns`` (ns since the Unix epoch, >= 0)."""
    sec, nsec = divmod(max(int(t_ns), 0), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


#: decimals kept for display (1 um, 1e-7 of a unit quaternion): short JSON that compresses well
POSITION_DECIMALS, QUATERNION_DECIMALS = 6, 7


def vec3(p: Sequence[float]) -> dict[str, float]:
    """Foxglove Vector3 of ``p`` (m, to the micrometre)."""
    n = POSITION_DECIMALS
    return {"x": round(float(p[0]), n), "y": round(float(p[1]), n), "z": round(float(p[2]), n)}


def quat(q_wxyz: Sequence[float]) -> dict[str, float]:
    """Foxglove Quaternion {x, y, z, w} of a scalar-first quaternion [w, x, y, z] (to 1e-7)."""
    n = QUATERNION_DECIMALS
    return {"x": round(float(q_wxyz[1]), n), "y": round(float(q_wxyz[2]), n), "z": round(float(q_wxyz[3]), n),
            "w": round(float(q_wxyz[0]), n)}


def pose(p: Sequence[float], q_wxyz: Sequence[float]) -> dict[str, Any]:
    """Foxglove Pose: position ``p`` and orientation ``q_wxyz``."""
    return {"position": vec3(p), "orientation": quat(q_wxyz)}


def pose_in_frame(t_ns: int, p_ned_m: Sequence[float], q_wxyz: Sequence[float],
                  frame_id: str = NED_FRAME) -> dict[str, Any]:
    """``foxglove.PoseInFrame`` of a body (FRD -> NED quaternion) at ``p_ned_m`` in the ``ned`` frame."""
    return {"timestamp": ftime(t_ns), "frame_id": frame_id, "pose": pose(p_ned_m, q_wxyz)}


def poses_in_frame(t_ns: int, poses: list[dict[str, Any]], frame_id: str = NED_FRAME) -> dict[str, Any]:
    """``foxglove.PosesInFrame`` of a list of :func:`pose` dicts."""
    return {"timestamp": ftime(t_ns), "frame_id": frame_id, "poses": poses}


def _transform(stamp: dict[str, int], parent: str, child: str, translation: dict[str, float],
               rotation: dict[str, float]) -> dict[str, Any]:
    return {"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": child,
            "translation": translation, "rotation": rotation}


def frame_transforms(t_ns: int, p_ned_m: Sequence[float], q_wxyz: Sequence[float]) -> dict[str, Any]:
    """``foxglove.FrameTransforms``: world -> ned (fixed), ned -> base_link_frd (the vehicle), -> base_link.

    Each transform is the child frame's pose in its parent (Foxglove's and ROS's convention).
    The fixed ones are repeated in every message so any time of the log has a complete tree.
    """
    stamp = ftime(t_ns)
    return {"transforms": [
        _transform(stamp, WORLD_FRAME, NED_FRAME, dict(_ZERO), dict(NED_IN_WORLD)),
        _transform(stamp, NED_FRAME, BODY_FRD_FRAME, vec3(p_ned_m), quat(q_wxyz)),
        _transform(stamp, BODY_FRD_FRAME, BODY_FLU_FRAME, dict(_ZERO), dict(FLU_IN_FRD)),
    ]}


def location_fix(t_ns: int, lat_deg: float, lon_deg: float, alt_m: float,
                 frame_id: str = BODY_FLU_FRAME) -> dict[str, Any]:
    """``foxglove.LocationFix`` (WGS84 degrees to 1e-7 and altitude AMSL in m to the mm, as MAVLink's; covariance unknown)."""
    return {"frame_id": frame_id, "timestamp": ftime(t_ns), "latitude": round(float(lat_deg), 7),
            "longitude": round(float(lon_deg), 7), "altitude": round(float(alt_m), 3), "position_covariance": [0.0] * 9,
            "position_covariance_type": 0}


def log(t_ns: int, level: int, message: str, name: str) -> dict[str, Any]:
    """``foxglove.Log`` (``level`` a foxglove.LogLevel value, see :data:`LOG_LEVELS`)."""
    return {"timestamp": ftime(t_ns), "level": int(level), "message": str(message), "name": str(name),
            "file": "", "line": 0}


def severity_level(severity: int) -> int:
    """foxglove.LogLevel of a MAVLink MAV_SEVERITY (0..7; anything else UNKNOWN)."""
    return SEVERITY_LEVEL[severity] if 0 <= severity < len(SEVERITY_LEVEL) else 0

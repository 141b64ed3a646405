"""Check a flight log's ``foxglove.*`` messages against Foxglove's published JSON Schemas.

The schemas are copies of github.com/foxglove/schemas ``schemas/jsonschema/*.json``
(tests/data/foxglove/README.md names the commits). The published schemas list no required
fields and allow extra ones; :func:`strict` makes every listed field required and no other
allowed, so "valid" here means: field names and types exactly as Foxglove defines them.
Also checked: schema encoding ``jsonschema``, message encoding ``json``, each message's
timestamp equal to its MCAP log time, unit quaternions, and frame ids of the documented tree.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from jsonschema import Draft202012Validator
from mcap.reader import make_reader

from ddpi_mav.frames import rotation_from_quat

DATA_DIR = Path(__file__).resolve().parents[2] / "data" / "foxglove"
FRAMES = {"world", "ned", "base_link_frd", "base_link"}
#: schema name -> [(topic, log_time_ns, message), ...]
Messages = dict[str, list[tuple[str, int, dict[str, Any]]]]


def published_schema(name: str) -> dict[str, Any]:
    """The published JSON Schema of ``foxglove.<Name>`` (a copy in tests/data/foxglove)."""
    return json.loads((DATA_DIR / f"{name.removeprefix('foxglove.')}.json").read_text())


def strict(schema: Any) -> Any:
    """``schema`` with every object's properties required and nothing else allowed (recursively)."""
    if isinstance(schema, list):
        return [strict(s) for s in schema]
    if not isinstance(schema, dict):
        return schema
    out = {k: strict(v) for k, v in schema.items()}
    if "properties" in schema:
        out["required"] = list(schema["properties"])
        out["additionalProperties"] = False
    return out


def foxglove_messages(path: Path, clock: str = "log_time") -> Messages:
    """``{schema name: [(topic, time_ns, message), ...]}`` of every ``foxglove.*`` channel.

    ``clock``: ``"log_time"`` (host time, what the header stamps carry) or ``"publish_time"`` (the
    vehicle's boot time; in lockstep the host clock runs at another pace).
    """
    out: Messages = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        names = {i: s.name for i, s in summary.schemas.items()}
        topics = [c.topic for c in summary.channels.values() if names.get(c.schema_id, "").startswith("foxglove.")]
        for schema, channel, message in reader.iter_messages(topics=topics) if topics else ():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json", channel.topic
            out[schema.name].append((channel.topic, getattr(message, clock), json.loads(message.data)))
    return out


def _ns(stamp: dict[str, int]) -> int:
    return stamp["sec"] * 1_000_000_000 + stamp["nsec"]


def _quats(message: Any) -> list[dict[str, float]]:
    if isinstance(message, dict):
        found = [message] if set(message) == {"x", "y", "z", "w"} else []
        return found + [q for v in message.values() for q in _quats(v)]
    if isinstance(message, list):
        return [q for v in message for q in _quats(v)]
    return []


def check_foxglove_log(path: Path) -> dict[str, int]:
    """Validate every ``foxglove.*`` message of ``path``; the message count per schema name."""
    return check_foxglove_messages(foxglove_messages(path))


def check_foxglove_messages(msgs: Messages) -> dict[str, int]:
    """Validate every message of :func:`foxglove_messages`; the message count per schema name."""
    counts = {}
    for name, messages in msgs.items():
        validator = Draft202012Validator(strict(published_schema(name)))
        for topic, log_time, message in messages:
            errors = [e.message for e in validator.iter_errors(message)]
            assert not errors, f"{topic} ({name}): {errors[:3]}"
            stamps = [t["timestamp"] for t in message["transforms"]] if "transforms" in message else [message["timestamp"]]
            assert all(_ns(s) == log_time for s in stamps), topic
            for q in _quats(message):
                assert abs(np.linalg.norm([q["w"], q["x"], q["y"], q["z"]]) - 1.0) < 1e-6, topic
            frames = {message.get("frame_id")} | {t[k] for t in message.get("transforms", [])
                                                  for k in ("parent_frame_id", "child_frame_id")}
            assert frames - {None} <= FRAMES, (topic, frames)
        counts[name] = len(messages)
    return counts


def _matrix(q: dict[str, float]) -> np.ndarray:
    return rotation_from_quat([q["w"], q["x"], q["y"], q["z"]])


def in_world(transforms: list[dict[str, Any]], child: str, point: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
    """``point`` (in frame ``child``) expressed in ``world`` by chaining the transforms (child pose in parent)."""
    by_child = {t["child_frame_id"]: t for t in transforms}
    p, frame = np.asarray(point, dtype=float), child
    while frame != "world":
        t = by_child[frame]
        tr = t["translation"]
        p = _matrix(t["rotation"]) @ p + np.array([tr["x"], tr["y"], tr["z"]])
        frame = t["parent_frame_id"]
    return p


def as_seen_in_3d(msgs: Messages, last_s: float = 10.0) -> tuple[float, float]:
    """What the 3D view shows over the reference's last ``last_s`` (``msgs``' clock), from the foxglove topics alone.

    Returns the RMS distance (m) between the vehicle (``base_link`` in ``world``, by the
    transform tree) and the reference pose (``ned``, put in ``world`` by the same tree), and
    the vehicle's lowest height above the world origin (m, world z up).
    """
    tfs = msgs["foxglove.FrameTransforms"]
    t_tf = np.array([t for _, t, _ in tfs], dtype=float)
    vehicle = np.array([in_world(m["transforms"], "base_link") for _, _, m in tfs])
    refs = [(t, m) for topic, t, m in msgs["foxglove.PoseInFrame"] if topic == "/foxglove/reference/pose"]
    t_ref = np.array([t for t, _ in refs], dtype=float)
    keep = t_ref >= t_ref[-1] - last_s * 1e9
    tree = tfs[-1][2]["transforms"]  # world -> ned is fixed
    ref = np.array([in_world(tree, "ned", [m["pose"]["position"][k] for k in "xyz"])
                    for (_, m), k in zip(refs, keep) if k])
    at = np.stack([np.interp(t_ref[keep], t_tf, vehicle[:, i]) for i in range(3)], axis=1)
    rms = float(np.sqrt(np.mean(np.sum((at - ref) ** 2, axis=1))))
    return rms, float(at[:, 2].min())


def check_flight_log(path: Path) -> tuple[dict[str, int], float, float]:
    """A flight's log: every foxglove.* message valid, all five schemas present; with :func:`as_seen_in_3d`."""
    msgs = foxglove_messages(path)
    counts = check_foxglove_messages(msgs)
    assert set(counts) == {"foxglove.PoseInFrame", "foxglove.PosesInFrame", "foxglove.FrameTransforms",
                           "foxglove.LocationFix", "foxglove.Log"}, counts
    rms, lowest = as_seen_in_3d(foxglove_messages(path, clock="publish_time"))  # vehicle time
    print(f"\nfoxglove messages {counts}; in 3D, last 10 s: vehicle {rms:.3f} m RMS from the reference, "
          f"lowest {lowest:.2f} m up")
    return counts, rms, lowest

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


def foxglove_messages(path: Path) -> dict[str, list[tuple[str, int, dict[str, Any]]]]:
    """``{schema name: [(topic, log_time_ns, message), ...]}`` of every ``foxglove.*`` channel."""
    out: dict[str, list[tuple[str, int, dict[str, Any]]]] = defaultdict(list)
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json", channel.topic
            out[schema.name].append((channel.topic, message.log_time, json.loads(message.data)))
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
    counts = {}
    for name, messages in foxglove_messages(path).items():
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

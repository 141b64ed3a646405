"""What ``ddpi-mav inspect`` shows about a flight log: topics, counts, rates, gaps, loss (pure)."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from ddpi_mav.flightlog.reader import FlightLog, TopicData

LINK_TOPIC = "/ddpi/link"
GAP_FACTOR = 3.0  # a gap is an interval longer than this many median periods


def topic_summary(data: TopicData) -> dict[str, Any]:
    """Count, vehicle-time span, rate, gaps and monotonicity of one topic."""
    n = len(data)
    out: dict[str, Any] = {"count": n, "schema": data.schema_name, "encoding": data.message_encoding,
                           "schema_encoding": data.schema_encoding}
    t = data.fields.get("t_boot_s")
    times = t[np.isfinite(t)] if t is not None and t.dtype != object and t.ndim == 1 else np.array([])
    clock = "vehicle"
    if times.size < 2:
        times, clock = data.log_time_ns.astype(np.float64) * 1e-9, "host"
    out["clock"] = clock
    if times.size >= 1:
        out["first_s"], out["last_s"] = float(times[0]), float(times[-1])
    if times.size >= 2:
        dt = np.diff(times)
        span = float(times[-1] - times[0])
        positive = dt[dt > 0]
        median = float(np.median(positive)) if positive.size else 0.0
        out.update(duration_s=span, rate_hz=(times.size - 1) / span if span > 0 else None,
                   max_gap_s=float(dt.max()), gaps=int((dt > GAP_FACTOR * median).sum()) if median else 0,
                   non_monotonic=int((dt < 0).sum()))
    return out


def log_summary(log: FlightLog) -> dict[str, Any]:
    """A JSON-ready summary of a flight log."""
    log_times = [d.log_time_ns for d in log.topics.values() if len(d)]
    duration = 0.0
    if log_times:
        lo = min(int(t.min()) for t in log_times)
        hi = max(int(t.max()) for t in log_times)
        duration = (hi - lo) * 1e-9
    return {
        "path": str(log.path), "size_bytes": log.size_bytes, "sha256": log.digest,
        "messages": log.message_count, "duration_s": duration,
        "truncated": log.truncated, "dropped_bytes": log.dropped_bytes,
        "salvaged_messages": log.salvaged_messages, "dropped_messages_estimate": log.dropped_messages_estimate,
        "damaged_chunks": log.damaged_chunks,
        "topics": {name: topic_summary(data) for name, data in sorted(log.topics.items())},
        "link": link_summary(log), "metadata": log.metadata,
    }


def link_summary(log: FlightLog) -> dict[str, Any] | None:
    """The last ``/ddpi/link`` record (loss counters), or None if the log has none."""
    data = log.topics.get(LINK_TOPIC)
    if data is None or not len(data):
        return None
    keys = ("received", "lost", "duplicates", "reordered", "bad_frames", "unknown_frames", "datagrams",
            "others_frames", "others_datagrams")
    out: dict[str, Any] = {}
    for k in keys:
        col = data.fields.get(k)
        if col is not None and col.dtype != object and np.isfinite(col[-1]):
            out[k] = int(col[-1])
    expected = out.get("received", 0) + out.get("lost", 0)
    out["loss_pct"] = 100.0 * out.get("lost", 0) / expected if expected else 0.0
    return out


def format_summary(summary: dict[str, Any]) -> str:
    """Human-readable text of :func:`log_summary`."""
    lines = [f"{summary['path']}: {summary['messages']} messages, {summary['duration_s']:.1f} s, "
             f"{summary['size_bytes']} bytes, sha256 {summary['sha256'][:16]}"]
    if summary["truncated"]:
        lines.append(f"TRUNCATED: recovered what it holds; {summary['dropped_bytes']} bytes dropped "
                     f"(~{summary['dropped_messages_estimate']} messages), "
                     f"{summary['salvaged_messages']} salvaged from a partial chunk")
    if summary["damaged_chunks"]:
        lines.append(f"damaged chunks skipped: {summary['damaged_chunks']}")
    w = max([36] + [len(name) + 2 for name in summary["topics"]])
    lines.append(f"{'topic':<{w}}{'count':>8}{'rate_hz':>9}{'span_s':>9}{'max_gap_s':>10}{'gaps':>6}  clock")
    for name, t in summary["topics"].items():
        rate = t.get("rate_hz")
        lines.append(f"{name:<{w}}{t['count']:>8}{rate if rate is not None else float('nan'):>9.1f}"
                     f"{t.get('duration_s', 0.0):>9.2f}{t.get('max_gap_s', 0.0):>10.3f}{t.get('gaps', 0):>6}"
                     f"  {t['clock']}" + (f"  NON-MONOTONIC x{t['non_monotonic']}" if t.get("non_monotonic") else ""))
    link = summary["link"]
    if link:
        lines.append(f"link: received {link.get('received', 0)}, lost {link.get('lost', 0)} "
                     f"({link['loss_pct']:.2f} %), duplicates {link.get('duplicates', 0)}, "
                     f"reordered {link.get('reordered', 0)}, bad frames {link.get('bad_frames', 0)}"
                     + (f"; from elsewhere: {link['others_frames']} frames of other systems, "
                        f"{link.get('others_datagrams', 0)} datagrams from other addresses"
                        if "others_frames" in link else ""))
    for name, record in summary["metadata"].items():
        lines.append(f"metadata {name}: " + json.dumps(record, sort_keys=True))
    return "\n".join(lines)

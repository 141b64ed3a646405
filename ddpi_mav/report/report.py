"""Write a flight report: ``DIR/report.md`` (metrics tables, figures), ``DIR/metrics.json``, ``DIR/*.png``.

>>> result = write_report("fly.mcap", "report/", baseline="fly_pd.mcap", laws="laws.json")  # doctest: +SKIP
>>> result.report_md, [f.file for f in result.figures]                                      # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ddpi_mav.errors import ConfigError, LogFormatError
from ddpi_mav.flightlog import FlightLog, read_flight_log
from ddpi_mav.flightlog import schema as topics
from ddpi_mav.report.metrics import (
    ATTITUDE_AXES, ATTITUDE_TOPIC, DEFAULT_SETTLE_S, POSITION_AXES, POSITION_TOPIC, FlightMetrics, TrackingSeries,
    comparison, finite_json, flight_metrics, tracking_series,
)

DEG = 180.0 / math.pi


@dataclass(frozen=True)
class ReportFigure:
    """One PNG of the report: its file name inside the report folder and its title."""

    file: str
    title: str


@dataclass(frozen=True)
class ReportResult:
    """What :func:`write_report` wrote and the metrics it computed (as in ``metrics.json``)."""

    out_dir: Path
    report_md: Path
    metrics_json: Path
    figures: tuple[ReportFigure, ...]
    metrics: dict[str, Any]


@dataclass(frozen=True)
class _Flight:
    log: FlightLog
    label: str
    metrics: FlightMetrics
    series: TrackingSeries | None


def write_report(flight: str | Path, out_dir: str | Path, *, baseline: str | Path | None = None,
                 laws: str | Path | None = None, settle_s: float = DEFAULT_SETTLE_S,
                 labels: tuple[str, str] | None = None) -> ReportResult:
    """Metrics and figures of ``flight`` (optionally against ``baseline`` and with a laws file).

    Raises LogFormatError for a file that is not a flight log (or holds no position, attitude or
    reference data), LawsFormatError for a bad laws file, ConfigError if ``out_dir`` cannot be made.
    """
    main = _load(flight, settle_s, labels[0] if labels else None)
    base = _load(baseline, settle_s, labels[1] if labels else None) if baseline is not None else None
    if base is not None and base.label == main.label:
        base = _Flight(base.log, base.label + " (baseline)", base.metrics, base.series)
    law_set = _load_laws(laws) if laws is not None else None
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError(f"cannot create report folder {str(out)!r}: {error.strerror or error}") from None
    figures = _figures(main, base, law_set, out, settle_s)
    metrics: dict[str, Any] = {"settle_s": settle_s, "flight": {"label": main.label, **main.metrics.to_dict()}}
    if base is not None:
        metrics["baseline"] = {"label": base.label, **base.metrics.to_dict()}
        metrics["comparison"] = finite_json(comparison(main.metrics, base.metrics))
    if law_set is not None:
        metrics["laws"] = {"path": str(laws), **laws_summary(law_set)}
    metrics["figures"] = [{"file": f.file, "title": f.title} for f in figures]
    metrics_json = out / "metrics.json"
    metrics_json.write_text(json.dumps(metrics, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    report_md = out / "report.md"
    report_md.write_text(_markdown(main, base, metrics, figures), encoding="utf-8")
    return ReportResult(out, report_md, metrics_json, tuple(figures), metrics)


def _load(path: str | Path, settle_s: float, label: str | None) -> _Flight:
    log = read_flight_log(path)
    if not {POSITION_TOPIC, ATTITUDE_TOPIC, topics.REFERENCE_TOPIC} & set(log.topics):
        have = ", ".join(sorted(log.topics)) or "none"
        raise LogFormatError(f"{path}: no {POSITION_TOPIC}, {ATTITUDE_TOPIC} or {topics.REFERENCE_TOPIC} "
                             f"in this log, nothing to report (topics: {have})")
    metrics = flight_metrics(log, settle_s)
    return _Flight(log, label or _label(log, metrics), metrics, tracking_series(log))


def _label(log: FlightLog, metrics: FlightMetrics) -> str:
    meta = log.metadata.get(topics.METADATA_NAME, {})
    if meta.get("laws"):
        return "learned"
    if meta.get("policy") == "autopilot":
        return "autopilot"
    return {"fly": "PD", "collect": "PD + exploration", "record": "recorded"}.get(metrics.command or "", log.path.stem)


def _load_laws(path: str | Path):
    from ddpi_mav.learn.laws import ControlLaws  # LawsFormatError for anything it does not understand

    return ControlLaws.load(path)


def laws_summary(laws: Any) -> dict[str, Any]:
    """Per loop: iterations, convergence, last weight change and residual, diagnostics, feedback gain."""
    out: dict[str, Any] = {}
    for loop in ("position", "attitude"):
        law = getattr(laws, loop)
        if law is None:
            out[loop] = None
            continue
        last = law.convergence[-1] if law.convergence else {}
        out[loop] = finite_json({
            "iterations": law.iterations, "converged": law.converged,
            "last_weight_change": last.get("weight_change"), "last_residual": last.get("residual"),
            "convergence": list(law.convergence), "diagnostics": law.diagnostics,
            "feedback_gain": law.feedback_gain().tolist(), "lambda": law.discount,
        })
    return out


# -- figures ---------------------------------------------------------------------------------------
def _figures(main: _Flight, base: _Flight | None, laws: Any, out: Path, settle_s: float) -> list[ReportFigure]:
    from ddpi_mav.report import plots  # matplotlib is imported once the inputs have been read and checked

    figs: list[ReportFigure] = []

    def add(file: str, title: str, draw) -> None:
        draw(out / file, title)
        figs.append(ReportFigure(file, title))

    name = main.log.path.name
    s = main.series
    if s is not None:
        m = main.metrics
        unit, scale = plots.length_unit(s.e_pos_ned_m[s.t_s >= settle_s] if np.any(s.t_s >= settle_s) else s.e_pos_ned_m)
        add("position_error.png", f"Position tracking error per axis (NED), {main.label}: {name}",
            lambda p, t: plots.plot_axis_errors(s.t_s, s.e_pos_ned_m, p, t, POSITION_AXES, unit, scale,
                                                settle_s=settle_s, stats=m.position_m))
        if s.e_att_rad is not None:
            add("attitude_error.png", f"Attitude tracking error per axis (Euler), {main.label}: {name}",
                lambda p, t: plots.plot_axis_errors(s.t_s, s.e_att_rad, p, t, ATTITUDE_AXES, "deg", DEG,
                                                    settle_s=settle_s, stats=m.attitude_rad))
        bp = base.series.p_ned_m if base is not None and base.series is not None else None
        add("trajectory_3d.png", f"3D trajectory vs reference, {main.label}" + (f" and {base.label}" if bp is not None else ""),
            lambda p, t: plots.plot_trajectory_3d(s.p_ned_m, p, t, s.p_ref_ned_m, bp,
                                                  (main.label, base.label if base else "")))
    else:
        _telemetry_figures(main, add)
    if base is not None and s is not None and base.series is not None and main.metrics.position_m and base.metrics.position_m:
        add("comparison.png", f"{main.label} vs {base.label}: position tracking error",
            lambda p, t: plots.plot_comparison((s, base.series), (main.metrics.position_m, base.metrics.position_m),
                                               p, t, (main.label, base.label), settle_s))
    if laws is not None:
        hist = {loop: list(getattr(laws, loop).convergence) for loop in ("position", "attitude")
                if getattr(laws, loop) is not None}
        add("convergence.png", "Policy iteration convergence per loop (from the laws file)",
            lambda p, t: plots.plot_convergence(hist, p, t))
    return figs


def _telemetry_figures(main: _Flight, add) -> None:
    """For logs without a reference: position/attitude over time and the 3D path."""
    from ddpi_mav.report import plots

    pos, att = main.log.topics.get(POSITION_TOPIC), main.log.topics.get(ATTITUDE_TOPIC)
    t0 = min(float(np.nanmin(d["t_boot_s"])) for d in (pos, att) if d is not None and len(d))
    p = np.stack([pos[k] for k in ("x", "y", "z")], axis=1) if pos is not None and len(pos) else None
    e = np.stack([att[k] for k in ATTITUDE_AXES], axis=1) if att is not None and len(att) else None
    if e is not None:
        e[:, 2] = np.unwrap(e[:, 2])  # continuous yaw for the plot
    tp = pos["t_boot_s"] - t0 if p is not None else None
    ta = att["t_boot_s"] - t0 if e is not None else None
    add("telemetry.png", f"Position and attitude telemetry (no reference logged): {main.log.path.name}",
        lambda path, t: plots.plot_telemetry(tp, p, ta, e, path, t))
    if p is not None:
        add("trajectory_3d.png", f"3D trajectory (no reference logged): {main.log.path.name}",
            lambda path, t: plots.plot_trajectory_3d(p, path, t, labels=(main.label, "")))


# -- markdown --------------------------------------------------------------------------------------
def _markdown(main: _Flight, base: _Flight | None, metrics: dict, figures: list[ReportFigure]) -> str:
    flights = [main] + ([base] if base is not None else [])
    lines = [f"# Flight report: {main.log.path.name}", ""]
    for f in flights:
        m = f.metrics
        lines.append(f"- **{f.label}**: `{f.log.path}` (sha256 `{f.log.digest[:12]}`), command "
                     f"`{m.command or '?'}`, inner loop `{m.inner or '?'}`, stop `{m.stop_reason or '?'}`"
                     + (f", tracked {m.tracking_s:.1f} s" if m.position_m is not None else ""))
    for f in flights:
        lines += [f"- note ({f.label}): {n}" for n in f.metrics.notes]
    lines += ["", f"## Tracking metrics (after the first {metrics['settle_s']:g} s of tracking, vehicle clock)", ""]
    if any(f.metrics.position_m is not None for f in flights):
        lines += _metrics_table(flights, metrics.get("comparison"))
    else:
        lines += ["No tracking metrics: the log holds no reference to compare the telemetry with (see the notes); "
                  "the figures show the telemetry itself."]
    if "laws" in metrics:
        lines += ["", "## Learned laws", ""] + _laws_table(metrics["laws"])
    lines += ["", "## Figures", ""]
    for fig in figures:
        lines += [f"### {fig.title}", "", f"![{fig.title}]({fig.file})", ""]
    lines += ["All numbers are also in `metrics.json`."]
    return "\n".join(lines) + "\n"


def _metrics_table(flights: list[_Flight], comp: dict | None) -> list[str]:
    head = "| metric | " + " | ".join(f.label for f in flights) + (" | baseline / flight |" if comp else " |")
    rows = [head, "|---" * (len(flights) + 1 + bool(comp)) + "|"]

    def row(name: str, values: list[str], ratio: float | None = None) -> None:
        extra = (f" | {_fmt(ratio, '{:.1f}x')}" if ratio is not None else " | ") if comp else ""
        rows.append(f"| {name} | " + " | ".join(values) + extra + " |")

    pos = [f.metrics.position_m for f in flights]
    att = [f.metrics.attitude_rad for f in flights]
    tim = [f.metrics.timing for f in flights]
    mm = "{:.3g}"
    row("RMS position error (norm) [mm]", [_fmt(p.rms_norm * 1e3 if p else None, mm) for p in pos], (comp or {}).get("rms_ratio"))
    row("max position error (norm) [mm]", [_fmt(p.max_norm * 1e3 if p else None, mm) for p in pos], (comp or {}).get("max_ratio"))
    for k, axis in enumerate(POSITION_AXES):
        row(f"RMS {axis} error [mm]", [_fmt(p.rms[k] * 1e3 if p else None, mm) for p in pos])
    for k, axis in enumerate(POSITION_AXES):
        row(f"max {axis} error [mm]", [_fmt(p.max_abs[k] * 1e3 if p else None, mm) for p in pos])
    for k, axis in enumerate(ATTITUDE_AXES):
        row(f"RMS {axis} error [deg]", [_fmt(a.rms[k] * DEG if a else None, mm) for a in att])
    row("samples after settle", [str(p.samples) if p else "n/a" for p in pos])
    row("set-point rate, vehicle clock [Hz]", [_fmt(t["rate_vehicle_hz"] if t else None, "{:.2f}") for t in tim])
    row("set-point period p99, vehicle clock [ms]", [_fmt(t["period_vehicle"]["p99_ms"] if t else None, "{:.2f}") for t in tim])
    row("skipped ticks", [str(t["overruns"]) if t else "n/a" for t in tim])
    return rows


def _laws_table(laws: dict) -> list[str]:
    rows = ["| loop | iterations | converged | last weight change | last residual | rank / unknowns | condition |",
            "|---|---|---|---|---|---|---|"]
    for loop in ("position", "attitude"):
        s = laws.get(loop)
        if s is None:
            rows.append(f"| {loop} | not trained (the logs did not support it) | | | | | |")
            continue
        d = s.get("diagnostics") or {}
        rows.append(f"| {loop} | {s['iterations']} | {'yes' if s['converged'] else 'no'} | "
                    f"{_fmt(s['last_weight_change'], '{:.2e}')} | {_fmt(s['last_residual'], '{:.2e}')} | "
                    f"{d.get('rank', '?')} / {d.get('unknowns', '?')} | {_fmt(d.get('condition'), '{:.2e}')} |")
    for loop in ("position", "attitude"):
        s = laws.get(loop)
        if s is not None:
            gain = "\n".join("    " + "  ".join(f"{round(v, 4) + 0.0:9.4f}" for v in r) for r in s["feedback_gain"])
            rows += ["", f"{loop} feedback gain K (u = -K e, rows = inputs):", "", gain]
    return rows


def _fmt(value: Any, spec: str = "{:.4f}") -> str:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return "n/a"
    return spec.format(value)

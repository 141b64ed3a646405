"""Report figures as PNG files, headless (matplotlib's object API on the Agg canvas, no pyplot).

Each ``plot_*`` function draws one figure from values (no log reading) and writes it to
``path``; time axes are vehicle seconds since the tracking phase began, positions NED metres
(3D plots show north, east and up = -down), angles in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401 - registers the "3d" projection

from ddpi_mav.report.metrics import ATTITUDE_AXES, POSITION_AXES, ErrorStats, TrackingSeries

DPI = 110
_COLOURS = ("tab:blue", "tab:orange", "tab:green")
_FLIGHT, _BASELINE, _REF = "tab:blue", "tab:red", "black"


def _save(fig: Figure, path: str | Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    return Path(path)


def length_unit(values: np.ndarray) -> tuple[str, float]:
    """A readable unit for lengths of this size: ``("mm", 1e3)``, ``("cm", 1e2)`` or ``("m", 1.0)``."""
    v = np.abs(np.asarray(values, float))
    peak = float(np.nanmax(v)) if v.size and np.isfinite(v).any() else 1.0
    return ("mm", 1e3) if peak < 0.02 else ("cm", 1e2) if peak < 1.0 else ("m", 1.0)


def _settle(ax, settle_s: float) -> None:
    ax.axvspan(0.0, settle_s, color="0.9", zorder=0)
    ax.grid(True, alpha=0.4)


def plot_axis_errors(t_s: np.ndarray, error: np.ndarray, path: str | Path, title: str, axes: Sequence[str],
                     unit: str, scale: float = 1.0, settle_s: float = 5.0, stats: ErrorStats | None = None) -> Path:
    """Error per axis over time plus its norm (rows); the settle time is shaded grey."""
    e = np.asarray(error, float) * scale
    fig = Figure(figsize=(8.0, 7.5), layout="constrained")
    rows = fig.subplots(4, 1, sharex=True)
    for k, (ax, name) in enumerate(zip(rows, axes)):
        _settle(ax, settle_s)
        ax.plot(t_s, e[:, k], color=_COLOURS[k], lw=1.0)
        ax.axhline(0.0, color="0.5", lw=0.6)
        label = f"{name} [{unit}]"
        if stats is not None and stats.samples:
            label += f"\nRMS {stats.rms[k] * scale:.3g} {unit}"
        ax.set_ylabel(label)
    norm = np.linalg.norm(e, axis=1)
    _settle(rows[3], settle_s)
    rows[3].plot(t_s, norm, color="k", lw=1.0)
    rows[3].set_ylabel(f"norm [{unit}]")
    rows[3].set_xlabel("time since tracking start [s] (vehicle clock; grey: settle time, excluded from RMS)")
    fig.suptitle(title)
    return _save(fig, path)


def plot_trajectory_3d(p_ned_m: np.ndarray, path: str | Path, title: str, p_ref_ned_m: np.ndarray | None = None,
                       baseline_ned_m: np.ndarray | None = None, labels: tuple[str, str] = ("flight", "baseline")) -> Path:
    """3D path (north, east, up) of the flight, the reference (dashed) and optionally a baseline flight."""
    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")

    def draw(p: np.ndarray, **style) -> None:
        p = np.asarray(p, float)
        ax.plot(p[:, 0], p[:, 1], -p[:, 2], **style)

    if baseline_ned_m is not None:
        draw(baseline_ned_m, color=_BASELINE, lw=0.9, alpha=0.8, label=labels[1])
    draw(p_ned_m, color=_FLIGHT, lw=2.0, alpha=0.8, label=labels[0])
    if p_ref_ned_m is not None:  # on top, dashed: visible where the flight covers it
        draw(p_ref_ned_m, color=_REF, ls="--", lw=0.9, label="reference")
    start = np.asarray(p_ned_m, float)[0]
    ax.scatter([start[0]], [start[1]], [-start[2]], color=_FLIGHT, marker="o", s=20, label="start")
    ax.set_xlabel("north [m]")
    ax.set_ylabel("east [m]")
    ax.set_zlabel("up [m] (= -down)")
    ax.legend(loc="upper left")
    fig.suptitle(title)
    return _save(fig, path)


def plot_convergence(histories: dict[str, Sequence[dict]], path: str | Path, title: str) -> Path:
    """Per loop: relative weight change and residual per policy-iteration step (log scale)."""
    loops = [name for name, h in histories.items() if h]
    fig = Figure(figsize=(8.0, 3.4 * max(1, len(loops))), layout="constrained")
    grid = fig.subplots(max(1, len(loops)), 2, squeeze=False)
    for row, loop in zip(grid, loops):
        history = histories[loop]
        it = np.array([h.get("iteration", i + 1) for i, h in enumerate(history)], float)
        for ax, key, label in ((row[0], "weight_change", "relative weight change |W_i - W_i-1| / |W_i|"),
                               (row[1], "residual", "relative residual of the LS fit")):
            y = np.array([_num(h.get(key)) for h in history])
            ok = np.isfinite(y) & (y > 0)
            ax.semilogy(it[ok], y[ok], "o-", color=_FLIGHT)
            ax.set_title(f"{loop} loop: {label}", fontsize=9)
            ax.set_xlabel("iteration")
            ax.grid(True, which="both", alpha=0.4)
            ax.set_xticks(it)
        norms = np.array([_num(h.get("weight_norm")) for h in history])
        if np.isfinite(norms).any():
            twin = row[0].twinx()
            twin.plot(it, norms, "s--", color="tab:gray", ms=4)
            twin.set_ylabel("|W_i|", color="tab:gray")
    if not loops:
        grid[0][0].text(0.5, 0.5, "no convergence history in the laws file", ha="center", transform=grid[0][0].transAxes)
    fig.suptitle(title)
    return _save(fig, path)


def plot_comparison(series: tuple[TrackingSeries, TrackingSeries], stats: tuple[ErrorStats, ErrorStats],
                    path: str | Path, title: str, labels: tuple[str, str], settle_s: float = 5.0) -> Path:
    """Learned vs baseline: position error norm over time, and RMS / max after the settle time (bars)."""
    fig = Figure(figsize=(9.0, 7.0), layout="constrained")
    top, bottom = fig.subplots(2, 1, height_ratios=(1.2, 1.0))
    _settle(top, settle_s)
    norms = [np.linalg.norm(s.e_pos_ned_m, axis=1) for s in series]
    after = np.concatenate([n[s.t_s >= settle_s] for n, s in zip(norms, series)])
    unit, scale = length_unit(after if after.size else np.concatenate(norms))
    for s, norm, label, colour in zip(series, norms, labels, (_FLIGHT, _BASELINE)):
        top.plot(s.t_s, norm * scale, color=colour, lw=1.0, label=label)
    top.set_yscale("log")
    top.set_ylabel(f"position error norm [{unit}]")
    top.set_xlabel("time since tracking start [s] (vehicle clock)")
    top.legend()
    names = [*(f"RMS {a}" for a in POSITION_AXES), "RMS norm", "max norm"]
    x = np.arange(len(names))
    for k, (st, label, colour) in enumerate(zip(stats, labels, (_FLIGHT, _BASELINE))):
        values = np.array([*st.rms, st.rms_norm, st.max_norm]) * scale
        bars = bottom.bar(x + (k - 0.5) * 0.38, values, 0.38, color=colour, label=label)
        bottom.bar_label(bars, labels=[f"{v:.3g}" if np.isfinite(v) else "n/a" for v in values], fontsize=7)
    bottom.set_xticks(x, names)
    bottom.set_ylabel(f"error after {settle_s:g} s [{unit}]")
    bottom.legend()
    bottom.grid(True, axis="y", alpha=0.4)
    fig.suptitle(title)
    return _save(fig, path)


def plot_telemetry(t_s: np.ndarray, p_ned_m: np.ndarray | None, t_att_s: np.ndarray | None,
                   euler_rad: np.ndarray | None, path: str | Path, title: str) -> Path:
    """Position (NED) and attitude (Euler, deg) over time, for logs without a reference."""
    fig = Figure(figsize=(10.0, 6.5), layout="constrained")
    grid = fig.subplots(3, 2, sharex=True, squeeze=False)
    for k in range(3):
        for col, (t, values, axes, unit, scale) in enumerate(
                ((t_s, p_ned_m, POSITION_AXES, "m", 1.0), (t_att_s, euler_rad, ATTITUDE_AXES, "deg", 180 / math.pi))):
            ax = grid[k][col]
            ax.grid(True, alpha=0.4)
            if values is None:
                ax.text(0.5, 0.5, "not in the log", ha="center", transform=ax.transAxes)
                continue
            ax.plot(t, np.asarray(values)[:, k] * scale, color=_COLOURS[k], lw=1.0)
            ax.set_ylabel(f"{axes[k]} [{unit}]")
    for col in range(2):
        grid[2][col].set_xlabel("vehicle time since the first sample [s]")
    fig.suptitle(title)
    return _save(fig, path)


def _num(value: object) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan

"""Flight logs -> the position and attitude laws, model-free: the pipeline behind ``ddpi-mav train``.

:func:`train_laws` returns ``(ControlLaws, TrainReport)``. A loop the logs cannot support (no
torque data, no exploration, too short) is reported with an error naming the loop and what is
missing, its law is ``None``, and the other loop still trains; :func:`train_laws` raises only
when no requested loop could be trained. The live convergence table goes to ``out`` (a text
stream) if one is given; nothing else is printed.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from ddpi_mav import __version__
from ddpi_mav.errors import DataError, DdpiError, InsufficientExcitationError
from ddpi_mav.flightlog import load_training_logs
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, Trajectory, quadratic_matrix
from ddpi_mav.quad import dataset
from ddpi_mav.learn.laws import ControlLaw, ControlLaws
from ddpi_mav.quad import bandwidth, commanded, commanded_data, loops

#: relative tolerance on a negative eigenvalue of the learned value's error block (numerical noise is ~1e-5)
VALUE_PD_RTOL = 1e-3


@dataclass
class LoopReport:
    """How one loop trained: its law or the error that stopped it, and the diagnostics."""

    loop: str
    law: ControlLaw | None = None
    error: str | None = None
    comparison: dict | None = None

    @property
    def iterations(self) -> int:
        return 0 if self.law is None else self.law.iterations

    @property
    def converged(self) -> bool:
        return self.law is not None and self.law.converged


@dataclass
class TrainReport:
    """Per-loop reports (in the order trained) and the logs used."""

    loops: dict[str, LoopReport] = field(default_factory=dict)
    logs: list[dict] = field(default_factory=list)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"logs": self.logs, "wall_s": self.wall_s, "loops": {
            k: {"error": r.error, "iterations": r.iterations, "converged": r.converged, "comparison": r.comparison,
                "diagnostics": None if r.law is None else r.law.diagnostics} for k, r in self.loops.items()}}


def train_laws(
    log_paths: Sequence[str], loops_wanted: Sequence[str] = loops.LOOPS, settings: dict[str, loops.LoopSettings] | None = None,
    compare_stub: Any = None, allow_truncated: bool = False, out: TextIO | None = None,
) -> tuple[ControlLaws, TrainReport]:
    """Train the wanted loops from the logs; ``compare_stub``: None, True (stub defaults), a TOML path or params.

    Raises DdpiError (LogFormatError, ...) for an unusable log and when no wanted loop trains.
    """
    t0 = time.monotonic()
    settings = {**loops.DEFAULTS, **(settings or {})}
    say = (lambda text: print(text, file=out, flush=True)) if out is not None else (lambda text: None)
    data = [dataset.flight_data(log, allow_truncated=allow_truncated) for log in load_training_logs(log_paths, say)]
    report = TrainReport(logs=[d.describe() for d in data])
    for d in data:
        say(f"log {d.source}: {d.vehicle_type}, inner {d.inner or '?'}, {report.logs[data.index(d)]['tracked_s']:.1f} s "
            f"tracked in {len(d.segments)} segment(s), inputs from {d.thrust.source}")
    params = _stub_params(compare_stub)
    for loop in loops_wanted:
        rep = LoopReport(loop)
        report.loops[loop] = rep
        try:
            fitter = fit_position if loop == "position" else fit_attitude
            rep.law = fitter(data, settings[loop], say)
        except DdpiError as error:
            rep.error = f"{loop} loop: {error}"
            say(f"{loop} loop: NOT TRAINED: {error}")
            continue
        _summary(rep, say)
        if params is not None:
            rep.comparison = _compare(rep, params, settings[loop], say, data, compare_stub)
    report.wall_s = time.monotonic() - t0
    laws = ControlLaws(
        position=_law(report, "position"), attitude=_law(report, "attitude"),
        meta={"software_version": __version__, "created_unix_s": time.time(), "logs": report.logs,
              "errors": {k: r.error for k, r in report.loops.items() if r.error}, "train_wall_s": report.wall_s},
    )
    if laws.position is None and laws.attitude is None:
        raise DdpiError("; ".join(r.error or f"{r.loop} loop: not trained" for r in report.loops.values()))
    return laws, report


# -- fitting one loop -------------------------------------------------------------------------------
def fit_position(data: list[dataset.FlightData], settings: loops.LoopSettings, say) -> ControlLaw:
    """The position law from the tracking segments of every log (thrust gain, drag and offsets estimated first).

    Autopilot-path logs (attitude set-points): the commanded-input formulation with the inner loop's
    state (:mod:`ddpi_mav.quad.commanded`); torque logs: the realised input (the double integrator).
    """
    autopilot = all(d.torque is None and d.thrust.q_wxyz is not None for d in data) and settings.position_input != "realised"
    if autopilot:
        cpieces = [c for d in data for c in commanded_data.commanded_pieces(d, settings.smooth_hz, settings.kinematic_hz)]
        pieces = [c.piece for c in cpieces]
    else:
        pieces = [p for d in data for p in dataset.position_pieces(d, settings.smooth_hz)]
    _enough("position", [p.t_s for p in pieces])
    gain = loops.estimate_thrust_gain([(p.t_s, p.v_ned_m_s(), p.thrust_axis) for p in pieces])
    lag = None
    if autopilot:
        lag, at_lag, at_zero = commanded_data.inner_lag(cpieces, gain)
        autopilot = lag > commanded.INNER_LAG_LIMIT_S or settings.position_input == "commanded"
        say(f"position loop: the realised acceleration follows the commanded one {lag * 1000:.0f} ms late (relative RMS "
            f"mismatch {at_lag:.3f} at that lag, {at_zero:.3f} without): "
            + ("the attitude loop is part of the plant, learning from the commanded input" if autopilot else
               f"at most {commanded.INNER_LAG_LIMIT_S * 1000:.0f} ms, learning from the realised input (double integrator)"))
        pieces = [c.piece for c in cpieces]
        if not autopilot:  # the realised formulation with the measured velocity, as on the torque path
            pieces = [p for d in data for p in dataset.position_pieces(d, settings.smooth_hz)]
        else:
            settings, cpieces, gain = _consistency(data, settings, cpieces, gain, say)
            pieces = [c.piece for c in cpieces]
    say(f"position loop: thrust gain {gain.accel_per_thrust_m_s2:.5f} m/s^2 per unit thrust (hover thrust "
        f"{gain.hover_thrust:.5f}), linear drag {gain.drag_1_s[0]:.3f} / {gain.drag_1_s[1]:.3f} 1/s (horizontal / "
        f"vertical), offset {', '.join(f'{c:+.3f}' for c in gain.offset_m_s2)} m/s^2 NED; residual "
        f"{gain.residual_rms_m_s2:.2e} m/s^2 RMS over {gain.intervals} windows")
    gains = _behaviour("position", data)
    if autopilot:
        from ddpi_mav.quad.commanded_fit import check_stability, fit_commanded, pool_reason

        delay, fit = commanded_data.estimate_delay(cpieces, gain)
        say(f"position loop: inner-loop dead time {delay * 1000:.0f} ms (ARX residual "
            f"{fit['residual_at_best']:.4f}, {fit['residual_at_zero']:.4f} without the shift); commanded input "
            + ("shifted by it" if settings.shift_dead_time else "not shifted (the law then accounts for it)"))
        settings = settings.resolved(commanded=True)
        shift = delay if settings.shift_dead_time else 0.0  # unshifted: the inner-state model absorbs the dead time
        trajs = commanded_data.commanded_trajectories(cpieces, gain, shift)
        used = cpieces  # the stability check's inner model takes every segment, the law those the filter keeps
        if settings.consistent_data == "on":
            trajs, kept = commanded_data.consistent(trajs, gain, settings.observer_rad_s, settings.highpass_rad_s)
            if len(kept) < len(cpieces):
                say(f"position loop: {len(cpieces) - len(kept)} of {len(cpieces)} tracking segments too short for the "
                    f"high-pass's edges, left out")
            used = [cpieces[i] for i in kept]
            say(f"position loop: horizontal errors consistent with the realised acceleration above {settings.observer_rad_s:g} "
                f"rad/s, states and inputs high-passed at {settings.highpass_rad_s:g} rad/s"
                + (" (no constant input on north and east: the high-pass removes constants)" if settings.highpass_rad_s > 0 else ""))
        trajs, first_stage = commanded_data.instrumented(trajs, used, settings, delay, say)
        models = commanded_data.inner_models(cpieces, gain)
        apart = pool_reason(settings, models[0] is models[1])
        say("position loop: north and east " + (f"learned apart: {apart}" if apart else
            "learned as one law from both axes' data (their inner loops alike, costs equal, data high-passed)"))
        h = float(np.median(np.concatenate([np.diff(t.t) for t in trajs])))
        law, radii, margin = bandwidth.fit_with_margins(
            lambda s: fit_commanded(trajs, s, gains, say, pooled=apart is None),
            lambda law: check_stability(law, models, h, gain.drag_1_s[0], say), settings, models, h, gain.drag_1_s[0], say)
        law = _replace(law, diagnostics={**law.diagnostics, "instruments": first_stage, "closed_loop_radius": radii,
                                         "margins": margin, "horizontal_pooled": apart is None})
        law = _replace(law, diagnostics={**law.diagnostics, "dead_time_s": delay, "dead_time_fit": fit})
    else:
        settings = settings.resolved(commanded=False)
        law = _fit_loop("position", dataset.position_trajectories(pieces, gain), settings, gains, tuple(range(12)),
                        (0, 1, 2), say, "position")
    diag = {**law.diagnostics, "thrust_gain": gain.describe(), "inner_lag_s": lag}
    return _replace(law, hover_thrust=gain.hover_thrust, accel_per_thrust_m_s2=gain.accel_per_thrust_m_s2,
                    diagnostics=diag, logs=tuple(_log_refs(data)))


def _consistency(data, settings: loops.LoopSettings, cpieces, gain, say):
    """Settings, pieces and gain with the consistent-data choice made (:func:`commanded_data.wants_consistent`); when
    on, the pieces are rebuilt without the velocity correction (the observer takes its place) and the gain refitted."""
    use, why = commanded_data.wants_consistent(cpieces, gain, settings.consistent_data, settings.highpass_rad_s)
    say(f"position loop: {why}")
    if not use:
        return dataclasses.replace(settings, consistent_data="off"), cpieces, gain
    settings = dataclasses.replace(settings, consistent_data="on", kinematic_hz=0.0)
    cpieces = [c for d in data for c in commanded_data.commanded_pieces(d, settings.smooth_hz, 0.0)]
    gain = loops.estimate_thrust_gain([(c.piece.t_s, c.piece.v_ned_m_s(), c.piece.thrust_axis) for c in cpieces])
    return settings, cpieces, gain


def fit_attitude(data: list[dataset.FlightData], settings: loops.LoopSettings, say) -> ControlLaw:
    """The attitude law from the torque-mode logs (all three axes at once, or per axis)."""
    torque_logs = [d for d in data if d.torque is not None]
    if not torque_logs:
        raise DdpiError("no torque data: every log was flown with the autopilot's attitude controller "
                        "(--inner autopilot); collect with --inner torque to learn the attitude loop")
    settings = settings.resolved(commanded=False)
    trajs = [t for d in torque_logs for t in dataset.attitude_trajectories(d, settings.smooth_hz)]
    _enough("attitude", [t.t for t in trajs])
    gains = _behaviour("attitude", torque_logs)
    if not settings.per_axis:
        law = _fit_loop("attitude", trajs, settings, gains, tuple(range(12)), (0, 1, 2), say, "attitude")
        return _replace(law, logs=tuple(_log_refs(torque_logs)))
    parts = [_fit_loop("attitude", trajs, settings, gains, (2 * a, 2 * a + 1, 6 + 2 * a, 7 + 2 * a), (a,), say,
                       f"attitude/{('roll', 'pitch', 'yaw')[a]}") for a in range(3)]
    return _replace(_combine(parts), logs=tuple(_log_refs(torque_logs)))


def _fit_loop(loop, trajs, settings, gains, variables, axes, say, label) -> ControlLaw:
    """Policy iteration on the ``variables`` of the augmented state for the inputs ``axes``."""
    X_all = np.concatenate([t.X for t in trajs])
    active, excluded = loops.active_variables(loop, X_all, variables)
    width = 12
    crit = loops.basis_exponents(active, settings.critic_degrees, width)
    act = loops.basis_exponents(active, settings.actor_degrees, width)
    kp, kd = gains
    W0 = loops.pd_initial_weights(act, kp, kd, axes)
    names, units, in_names, in_units = loops.LOOP_NAMES[loop]
    Q = np.zeros((width, width))
    Q[:6, :6] = settings.Q_matrix()
    axis_vars = sorted({2 * a for a in axes} | {2 * a + 1 for a in axes})
    mask = np.zeros(6, bool)
    mask[axis_vars] = True
    Q[:6, :6] *= np.outer(mask, mask)
    R = settings.R_matrix()[np.ix_(axes, axes)]
    sub = [Trajectory(t.t, t.X, t.u[:, list(axes)]) for t in trajs]
    say(f"{label}: {len(active)} variables, {crit.shape[0]} critic + {act.shape[0] * len(axes)} actor unknowns"
        + (f"; excluded {', '.join(excluded)}" if excluded else ""))
    say(f"  {'iter':>4}  {'weight change':>13}  {'residual':>10}")
    trainer = PolicyIterationTrainer(
        Q, R, settings.discount, PolynomialBasis.from_exponents(crit), PolynomialBasis.from_exponents(act), W0,
        window_s=settings.window_s, tol=settings.tol, max_iter=settings.max_iter, var_names=list(names),
        estimator=settings.estimator, stride_s=settings.stride_s, iv_lag_s=settings.iv_lag_s,
        on_iteration=lambda i, change, resid: say(f"  {i:>4}  {change:>13.3e}  {resid:>10.3e}"))
    prefix = "" if label == loop else f"{label}: "
    try:
        trainer.fit(sub)
    except DdpiError as error:
        raise type(error)(f"{prefix}{error}") from None
    _check_fit(trainer, [in_names[a] for a in axes], settings, prefix)
    _check_value(crit, trainer.critic_weights_, axis_vars, [names[j] for j in axis_vars], prefix)
    W = np.zeros((act.shape[0], 3))
    W[:, list(axes)] = trainer.actor_weights_
    diag = {**trainer.diagnostics_, "excluded_variables": excluded, "initial_policy": {"kp": list(kp), "kd": list(kd)}}
    return ControlLaw(loop=loop, state_names=names, state_units=units, input_names=in_names, input_units=in_units,
                      actor_exponents=act, actor_weights=W, critic_exponents=crit, critic_weights=trainer.critic_weights_,
                      Q_e=settings.Q_matrix(), R=settings.R_matrix(), discount=settings.discount,
                      hover_thrust=0.5 if loop == "position" else None, iterations=trainer.n_iter_,
                      converged=bool(trainer.converged_), convergence=tuple(trainer.history_), diagnostics=diag,
                      settings=settings.describe())


def _check_fit(trainer: PolicyIterationTrainer, inputs: list[str], settings: loops.LoopSettings, prefix: str) -> None:
    """InsufficientExcitationError for inputs that are (nearly) functions of the state, or no convergence."""
    diag = trainer.diagnostics_
    ratios = np.atleast_1d(np.asarray(diag["excitation"], float))
    low = [f"{name} {r:.1e}" for name, r in zip(inputs, ratios) if r < loops.MIN_EXCITATION]
    if low:
        raise InsufficientExcitationError(
            f"{prefix}too little exploration: the realised input is a linear function of the state up to a fraction "
            f"({', '.join(low)}) below {loops.MIN_EXCITATION:g}; collect with exploration (--explore-*-amp)")
    if not trainer.converged_ and not settings.keep_unconverged:
        last = trainer.history_[-1]["weight_change"]
        raise InsufficientExcitationError(
            f"{prefix}policy iteration did not converge in {trainer.n_iter_} iterations (last relative weight change "
            f"{last:.1e} > {settings.tol:g}; rank {diag['rank']} of {diag['unknowns']}, condition {diag['condition']:.1e}); "
            "more or more varied data, or --keep-unconverged to write it anyway")


ATTITUDE_HINT = "for the attitude loop: collect with smaller --explore-pos-amp, see ddpi-mav train --help"


def _check_value(crit: np.ndarray, weights: np.ndarray, error_vars: list[int], names: list[str], prefix: str,
                 hint: str = ATTITUDE_HINT) -> None:
    """The learned cost-to-go must be positive definite in the tracking error (it integrates X'QX + u'Ru >= 0).

    A clearly negative eigenvalue means the iteration left the stabilising solution (data that do not
    follow the loop's model, e.g. a strongly driven attitude reference): refuse the law, model-free.
    """
    P = quadratic_matrix(PolynomialBasis.from_exponents(crit), weights)[np.ix_(error_vars, error_vars)]
    ev = np.linalg.eigvalsh(0.5 * (P + P.T))
    if ev[0] < -VALUE_PD_RTOL * max(float(np.abs(ev).max()), 1e-300):
        raise InsufficientExcitationError(
            f"{prefix}the learned value is not positive definite in the error ({', '.join(names)}): eigenvalues "
            f"{', '.join(f'{e:.3g}' for e in ev)}; the iteration left the stabilising solution, so the data do not support "
            f"this loop ({hint})")


def _combine(parts: list[ControlLaw], axis_names: tuple[str, ...] = ("roll", "pitch", "yaw"), merge=None) -> ControlLaw:
    """One law from per-axis laws: bases side by side, each axis's weights in its input column.

    ``merge(exponents, weights) -> (exponents, weights)`` folds monomials the axes share (a constant).
    """
    act = np.concatenate([p.actor_exponents for p in parts])
    W = np.concatenate([p.actor_weights for p in parts])
    crit = np.concatenate([p.critic_exponents for p in parts])
    w_v = np.concatenate([p.critic_weights for p in parts])
    if merge is not None:
        act, W = merge(act, W)
        crit, w_v = merge(crit, w_v[:, None])
        w_v = w_v[:, 0]
    n_it = max(p.iterations for p in parts)
    conv = tuple({"iteration": i + 1,
                  "weight_change": max((p.convergence[i]["weight_change"] for p in parts if i < len(p.convergence)), default=0.0),
                  "residual": max((p.convergence[i]["residual"] for p in parts if i < len(p.convergence)), default=0.0)}
                 for i in range(n_it))
    axes = {name: {"iterations": p.iterations, "converged": p.converged, **p.diagnostics}
            for name, p in zip(axis_names, parts)}
    diag = {"structure": "per-axis", "axes": axes,
            "rank": sum(p.diagnostics["rank"] for p in parts), "unknowns": sum(p.diagnostics["unknowns"] for p in parts),
            "condition": max(p.diagnostics["condition"] for p in parts), "windows": min(p.diagnostics["windows"] for p in parts),
            "undetermined_terms": [t for p in parts for t in p.diagnostics["undetermined_terms"]]}
    return _replace(parts[0], actor_exponents=act, actor_weights=W, critic_exponents=crit, critic_weights=w_v,
                    iterations=n_it, converged=all(p.converged for p in parts), convergence=conv, diagnostics=diag)


def _replace(law: ControlLaw, **changes: Any) -> ControlLaw:
    return dataclasses.replace(law, **changes)


def _behaviour(loop: str, data: list[dataset.FlightData]) -> tuple[np.ndarray, np.ndarray]:
    """PD gains of the behaviour policy (the admissible initial policy); DataError if no log says."""
    for d in data:
        gains = loops.behaviour_gains(loop, d.behaviour)
        if gains is not None:
            return gains
    raise DataError(f"no behaviour-policy gains in the logs' metadata (the initial policy of the {loop} loop)")


def _enough(loop: str, times: list[np.ndarray]) -> None:
    total = sum(float(t[-1] - t[0]) for t in times)
    if total < loops.MIN_TRAIN_S:
        raise DataError(f"too short: {total:.1f} s of tracking data in OFFBOARD (needs at least "
                                f"{loops.MIN_TRAIN_S:g} s)")


def _log_refs(data: list[dataset.FlightData]) -> list[dict]:
    return [{"path": d.source, "sha256": d.digest} for d in data]


def _law(report: TrainReport, loop: str) -> ControlLaw | None:
    rep = report.loops.get(loop)
    return None if rep is None else rep.law


def _stub_params(compare_stub: Any) -> Any:
    if compare_stub is None or compare_stub is False:
        return None
    from ddpi_mav.quad.model import load_stub_params

    if compare_stub is True or isinstance(compare_stub, str):
        return load_stub_params(None if compare_stub is True else compare_stub)
    return compare_stub


def _summary(rep: LoopReport, say) -> None:
    law, diag = rep.law, rep.law.diagnostics
    state = "converged" if law.converged else "NOT converged"
    say(f"{rep.loop} loop: {state} in {law.iterations} iterations; rank {diag.get('rank')} of {diag.get('unknowns')} "
        f"unknowns, condition {_num(diag.get('condition'))}, {diag.get('windows')} windows"
        + (f", undetermined: {', '.join(diag['undetermined_terms'][:6])}" if diag.get("undetermined_terms") else ""))
    K = law.feedback_gain()
    say(f"{rep.loop} loop: feedback gain K (u = -K e; rows {', '.join(law.input_names)}):")
    for name, row in zip(law.input_names, K):
        say(f"    {name:>13} " + " ".join(f"{v:9.4f}" for v in row))


def _compare(rep: LoopReport, params: Any, settings: loops.LoopSettings, say, data: list | None = None,
             source: Any = None) -> dict:
    from ddpi_mav.quad.model import compare

    if rep.law.formulation != "realised":
        return _compare_commanded(rep, source if source is True or isinstance(source, str) else params, settings, say,
                                  data or [])
    if rep.loop == "position" and getattr(params, "profile", None) == "px4":
        say("position loop: realised formulation (the input is the realised acceleration, the plant a double integrator "
            "with drag): compared with that model; the lagged-plant yardstick is for the commanded formulation")
    result = compare(rep.loop, rep.law.feedback_gain(), params, settings)
    say(f"{rep.loop} loop: learned vs model-based (discounted ARE of the stub's true parameters) feedback gains, "
        f"relative error {result['relative_error']:.2e}; lambda {settings.discount:g} vs the stability bound "
        f"{result['lambda_bound']:.3g} (seed appendix 3)")
    for name, a, b in zip(rep.law.input_names, result["K_learned"], result["K_model"]):
        say(f"    {name:>13} learned " + " ".join(f"{v:9.4f}" for v in a))
        say(f"    {'':>13} model   " + " ".join(f"{v:9.4f}" for v in b))
    rep.law = dataclasses.replace(rep.law, diagnostics={**rep.law.diagnostics, "model_comparison": result})
    return result


def _compare_commanded(rep: LoopReport, stub: Any, settings: loops.LoopSettings, say, data: list) -> dict:
    """The commanded formulation's yardstick (:mod:`ddpi_mav.quad.yardstick`; ``stub``: True, a stub TOML path or
    vehicle parameters); a one-line note where there is none."""
    from ddpi_mav.quad.yardstick import compare_commanded, load_stub_model

    try:
        result, lines = compare_commanded(rep.law, load_stub_model(stub), settings, data)
    except DdpiError as error:
        note = f"no model-based yardstick: {error}"
        say(f"{rep.loop} loop: {note}")
        return {"note": note}
    for line in lines:
        say(line)
    rep.law = dataclasses.replace(rep.law, diagnostics={**rep.law.diagnostics, "model_comparison": result})
    return result


def _num(x: Any) -> str:
    return "n/a" if x is None else f"{x:.2e}"

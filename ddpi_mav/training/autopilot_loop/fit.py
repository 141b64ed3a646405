"""Policy iteration for the autopilot-path position loop (commanded input, inner-loop state), per axis.

Each NED axis is learned on its own variables of the 18-value augmented state
(:func:`ddpi_mav.quad.commanded_state.axis_variables`): north and east on ``[e_p, e_v, a, adot, v_d, a_d]``
with the commanded acceleration as input, down on ``[e_p, e_v, v_d, a_d]`` with the realised one.
The bases carry a constant (actor) and linear terms (critic) so that constant offsets (estimate
biases, wind, a hover-thrust error) are learned, not assumed away; the learned constant input is
reported per axis. Cost: ``Q_e`` on ``[e_p, e_v]``, ``settings.q_inner`` on ``[a, adot]``, ``R``, lambda.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ddpi_mav.errors import ConfigError, InsufficientExcitationError
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, Trajectory
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad import commanded_state, loops
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.training.approximators import CONSTANT_SPAN, basis_exponents, pd_initial_weights
from ddpi_mav.training.checks import EXPLORATION_HINT, check_fit, check_value
from ddpi_mav.training.combine import combine_axes

AXES = commanded_state.AXES


def _active(X_all: np.ndarray, variables: tuple[int, ...]) -> tuple[list[int], dict[str, str]]:
    """Error and inner variables always; reference variables unless constant on the data."""
    active, excluded = [], {}
    for j in variables:
        if j < 12 or np.ptp(X_all[:, j]) > CONSTANT_SPAN:
            active.append(j)
        else:
            excluded[commanded_state.STATE_NAMES[j]] = f"constant on the data ({X_all[0, j]:.6g})"
    return active, excluded


def _cost(settings: LoopSettings, axis: int) -> np.ndarray:
    Q = np.zeros((commanded_state.WIDTH, commanded_state.WIDTH))
    q_e = np.asarray(settings.Q_e, float)
    Q[2 * axis, 2 * axis], Q[2 * axis + 1, 2 * axis + 1] = q_e[2 * axis], q_e[2 * axis + 1]
    if axis in commanded_state.HORIZONTAL:
        Q[6 + 2 * axis, 6 + 2 * axis], Q[7 + 2 * axis, 7 + 2 * axis] = settings.q_inner
    return Q


def fit_axis(trajs: list[Trajectory], settings: LoopSettings, gains, axis: int, say,
             label: str | None = None) -> ControlLaw:
    """The law of one axis (its input column only)."""
    label = label or f"position/{AXES[axis]}"
    settings = settings.resolved(commanded=True)
    X_all = np.concatenate([t.X for t in trajs])
    active, excluded = _active(X_all, commanded_state.axis_variables(axis))
    offsets = (0,) if settings.offsets else ()
    crit = basis_exponents(active, ((0, 1) if settings.offsets else ()) + settings.critic_degrees, commanded_state.WIDTH)
    act = basis_exponents(active, offsets + settings.actor_degrees, commanded_state.WIDTH)
    W0 = pd_initial_weights(act, gains[0], gains[1], (axis,))
    R = settings.R_matrix()[np.ix_([axis], [axis])]
    say(f"{label}: {len(active)} variables, {crit.shape[0]} critic + {act.shape[0]} actor unknowns"
        + (f"; excluded {', '.join(excluded)}" if excluded else ""))
    say(f"  {'iter':>4}  {'weight change':>13}  {'residual':>10}")
    trainer = PolicyIterationTrainer(
        _cost(settings, axis), R, settings.discount, PolynomialBasis.from_exponents(crit),
        PolynomialBasis.from_exponents(act), W0, window_s=settings.window_s, tol=settings.tol,
        max_iter=settings.max_iter, var_names=list(commanded_state.STATE_NAMES), estimator=settings.estimator,
        stride_s=settings.stride_s, iv_lag_s=settings.iv_lag_s,
        on_iteration=lambda i, change, resid: say(f"  {i:>4}  {change:>13.3e}  {resid:>10.3e}"))
    try:
        trainer.fit([Trajectory(t.t, t.X, t.u[:, [axis]], t.instrument_X,
                                None if t.instrument_u is None else t.instrument_u[:, [axis]]) for t in trajs])
    except InsufficientExcitationError as error:
        raise type(error)(f"{label}: {error}") from None
    name = loops.POSITION_INPUT_NAMES[axis]
    check_fit(trainer, [name], settings, f"{label}: ")
    check_value(crit, trainer.critic_weights_, [2 * axis, 2 * axis + 1], list(commanded_state.STATE_NAMES[2 * axis:2 * axis + 2]), f"{label}: ",
                 EXPLORATION_HINT)
    W = np.zeros((act.shape[0], 3))
    W[:, axis] = trainer.actor_weights_[:, 0]
    const = float(W[np.flatnonzero(act.sum(axis=1) == 0)[0], axis]) if settings.offsets else 0.0
    diag = {**trainer.diagnostics_, "excluded_variables": excluded, "constant_input_m_s2": const,
            "initial_policy": {"kp": list(gains[0]), "kd": list(gains[1])}}
    return ControlLaw(loop="position", state_names=commanded_state.STATE_NAMES, state_units=commanded_state.STATE_UNITS,
                      input_names=loops.POSITION_INPUT_NAMES, input_units=loops.POSITION_INPUT_UNITS,
                      actor_exponents=act, actor_weights=W, critic_exponents=crit, critic_weights=trainer.critic_weights_,
                      Q_e=settings.Q_matrix(), R=settings.R_matrix(), discount=settings.discount, hover_thrust=0.5,
                      iterations=trainer.n_iter_, converged=bool(trainer.converged_), convergence=tuple(trainer.history_),
                      diagnostics=diag, settings=settings.describe(), formulation=commanded_state.FORMULATION)


def _merge(exponents: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One row per distinct monomial (the axes share the constant), weights of equal rows added (each axis's
    actor weights sit in its own input column; the value is the sum of the axes' values)."""
    unique, inverse = np.unique(exponents, axis=0, return_inverse=True)
    out = np.zeros((unique.shape[0], weights.shape[1]))
    np.add.at(out, inverse.reshape(-1), weights)
    return unique, out


#: the permutation of ``X`` that puts east's variables in north's places and north's in east's
SWAP_NE = np.arange(commanded_state.WIDTH)
for _n, _e in ((0, 2), (1, 3), (6, 8), (7, 9), (12, 14), (13, 15)):
    SWAP_NE[_n], SWAP_NE[_e] = _e, _n


def _east_as_north(t: Trajectory) -> Trajectory:
    """East's data in north's places (states, instruments and the two horizontal inputs swapped)."""
    swap_u = lambda u: None if u is None else u[:, [1, 0, 2]]  # noqa: E731
    return Trajectory(t.t, t.X[:, SWAP_NE], swap_u(t.u), None if t.instrument_X is None else t.instrument_X[:, SWAP_NE],
                      swap_u(t.instrument_u))


def _north_as_east(law: ControlLaw) -> ControlLaw:
    """North's law acting on east's variables and input."""
    W = np.zeros_like(law.actor_weights)
    W[:, 1] = law.actor_weights[:, 0]
    return replace(law, actor_exponents=law.actor_exponents[:, SWAP_NE], critic_exponents=law.critic_exponents[:, SWAP_NE],
                   actor_weights=W)


def pool_reason(settings: LoopSettings, shared_inner_model: bool) -> str | None:
    """Why north and east are not learned as one law (:func:`fit_commanded`), None when they are: the setting, inner
    loops that differ (:func:`ddpi_mav.training.autopilot_loop.inner_model.fit_axis_models`), costs that differ, or data that keep
    constants (each axis then learns its own constant input)."""
    q_e, r = np.asarray(settings.Q_e, float), np.asarray(settings.R, float)  # q_inner is one pair for both axes
    if settings.pool_horizontal not in ("auto", "off"):
        raise ConfigError(f"pool_horizontal must be 'auto' or 'off', got {settings.pool_horizontal!r}")
    if settings.pool_horizontal == "off":
        return "--pool-horizontal off"
    if not shared_inner_model:
        return "their inner loops differ"
    if not (np.array_equal(q_e[0:2], q_e[2:4]) and r[0] == r[1]):
        return "their costs differ"
    if not (settings.consistent_data == "on" and settings.highpass_rad_s > 0):
        return "the data keep constants (each axis learns its own constant input)"
    return None


def fit_commanded(trajs: list[Trajectory], settings: LoopSettings, gains, say, pooled: bool = False) -> ControlLaw:
    """The three axes, combined into one 18-state law (bases side by side). ``pooled``: north and east are one law,
    learned from both axes' data (east's mapped onto north's variables; twice the windows for the same unknowns)."""
    highpassed = settings.consistent_data == "on" and settings.highpass_rad_s > 0  # horizontal data without constants: no constant input there
    horizontal = replace(settings, offsets=settings.offsets and not highpassed)
    if pooled:
        north = fit_axis(list(trajs) + [_east_as_north(t) for t in trajs], horizontal, gains, 0, say,
                         label="position/north+east")
        parts = [north, _north_as_east(north), fit_axis(trajs, settings, gains, 2, say)]
    else:
        parts = [fit_axis(trajs, horizontal if axis in commanded_state.HORIZONTAL else settings, gains, axis, say)
                 for axis in range(3)]
    law = combine_axes(parts, AXES, merge=_merge)
    offsets = [p.diagnostics["constant_input_m_s2"] for p in parts]
    say("position loop: learned constant input (offsets: bias, wind, hover-thrust error) "
        + ", ".join(f"{a} {c:+.3f}" for a, c in zip(AXES, offsets)) + " m/s^2")
    return law

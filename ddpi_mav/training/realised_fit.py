"""Policy iteration of one loop on the realised input and the 12-value augmented state ``X = [x - x_d, x_d]``.

The position loop of torque logs (and of autopilot logs whose inner loop is fast) and the attitude loop
(all three axes, or one axis's variables and input) are learned by :func:`fit_loop`; the autopilot path's
commanded formulation has its own (:mod:`ddpi_mav.training.autopilot_loop.fit`).
"""

from __future__ import annotations

import numpy as np

from ddpi_mav.errors import DdpiError
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, Trajectory
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad import loops
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.training.approximators import active_variables, basis_exponents, pd_initial_weights
from ddpi_mav.training.checks import check_fit, check_value


def fit_loop(loop: str, trajs: list[Trajectory], settings: LoopSettings, gains, variables: tuple[int, ...],
             axes: tuple[int, ...], say, label: str) -> ControlLaw:
    """Policy iteration on the ``variables`` of the augmented state for the inputs ``axes``."""
    X_all = np.concatenate([t.X for t in trajs])
    active, excluded = active_variables(loop, X_all, variables)
    width = 12
    crit = basis_exponents(active, settings.critic_degrees, width)
    act = basis_exponents(active, settings.actor_degrees, width)
    kp, kd = gains
    W0 = pd_initial_weights(act, kp, kd, axes)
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
    check_fit(trainer, [in_names[a] for a in axes], settings, prefix)
    check_value(crit, trainer.critic_weights_, axis_vars, [names[j] for j in axis_vars], prefix)
    W = np.zeros((act.shape[0], 3))
    W[:, list(axes)] = trainer.actor_weights_
    diag = {**trainer.diagnostics_, "excluded_variables": excluded, "initial_policy": {"kp": list(kp), "kd": list(kd)}}
    return ControlLaw(loop=loop, state_names=names, state_units=units, input_names=in_names, input_units=in_units,
                      actor_exponents=act, actor_weights=W, critic_exponents=crit, critic_weights=trainer.critic_weights_,
                      Q_e=settings.Q_matrix(), R=settings.R_matrix(), discount=settings.discount,
                      hover_thrust=0.5 if loop == "position" else None, iterations=trainer.n_iter_,
                      converged=bool(trainer.converged_), convergence=tuple(trainer.history_), diagnostics=diag,
                      settings=settings.describe())

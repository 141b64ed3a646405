"""Is the learned position law stable on the autopilot's attitude loop as the data show it? (numerics)

The commanded formulation's law acts through the attitude loop and its dead time. Before the law is
written, each horizontal axis is closed on the inner loop identified from the same data
(:func:`ddpi_mav.training.autopilot_loop.inner_model.inner_models`, ARX with its dead time) and the
closed loop's spectral radius must be below 1 (:func:`check_stability`); the cost of the law is not
involved.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ddpi_mav.errors import InsufficientExcitationError
from ddpi_mav.learn.laws import ControlLaw
from ddpi_mav.quad import commanded_state
from ddpi_mav.training.autopilot_loop.inner_model import InnerModel
from ddpi_mav.training.checks import EXPLORATION_HINT

AXES = commanded_state.AXES


def closed_loop_radius(model: InnerModel, h_s: float, drag_1_s: float, gains: ArrayLike) -> float:
    """Spectral radius of one horizontal axis under ``u = -K [e_p, e_v, a, adot]`` on the identified plant.

    Plant (sample period ``h_s``): ``p+ = p + h v``, ``v+ = (1 - d h) v + h a``, the :class:`InnerModel` driven by
    the commands issued ``D`` samples and more earlier; ``adot ~ (a_k - a_{k-1}) / h``. Below 1: stable through the
    inner loop and its dead time (the cost of the law is not involved). State: ``[p, v, a_k..a_{k-n+1},
    u_{k-1}..u_{k-D-n+1}]``.
    """
    kp, kv, ka, kd = (float(g) for g in gains)
    n, D, th = model.order, model.delay_steps, model.theta
    ia, iu, nu = 2, 2 + n, D + n - 1
    size = iu + nu
    command = np.zeros(size)
    command[[0, 1, ia, ia + 1]] = [-kp, -kv, -ka - kd / h_s, kd / h_s]
    M = np.zeros((size, size))
    M[0, :2] = [1.0, h_s]
    M[1, 1], M[1, ia] = 1.0 - drag_1_s * h_s, h_s
    M[ia, ia:ia + n] = th[:n]
    for j in range(n):  # b_j u_{k-D-j}
        lag = D + j
        if lag == 0:
            M[ia] += th[n + j] * command
        else:
            M[ia, iu + lag - 1] += th[n + j]
    for i in range(1, n):
        M[ia + i, ia + i - 1] = 1.0
    if nu:
        M[iu] = command
        for j in range(1, nu):
            M[iu + j, iu + j - 1] = 1.0
    return float(np.abs(np.linalg.eigvals(M)).max())


def check_stability(law: ControlLaw, models: list[InnerModel], h_s: float, drag_1_s: float, say) -> dict:
    """InsufficientExcitationError when the learned law is not stable on the inner loop identified from the data
    (:func:`~ddpi_mav.training.autopilot_loop.inner_model.inner_models`, :func:`closed_loop_radius`); returns
    the radii per axis."""
    K, K_rest = law.linear_gains()
    radii = {}
    for axis, model in zip(commanded_state.HORIZONTAL, models):
        gains = [K[axis, 2 * axis], K[axis, 2 * axis + 1], K_rest[axis, 2 * axis], K_rest[axis, 2 * axis + 1]]
        radii[AXES[axis]] = closed_loop_radius(model, h_s, drag_1_s, gains)
        if not radii[AXES[axis]] < 1.0:
            raise InsufficientExcitationError(
                f"position/{AXES[axis]}: the learned law K = [{', '.join(f'{g:.4g}' for g in gains)}] on [e_p, e_v, a, adot] "
                f"is not stable on the inner loop identified from the data (ARX({model.order}, {model.order}), dead time "
                f"{model.delay_steps * h_s * 1000:.0f} ms, {h_s * 1000:.0f} ms samples): spectral radius {radii[AXES[axis]]:.5f} "
                f">= 1; the data do not determine the inner-state gains well enough ({EXPLORATION_HINT})")
    shared = all(m is models[0] for m in models)
    which = (f"one for north and east, their own ones alike: ARX({models[0].order}, {models[0].order}), dead time "
             f"{models[0].delay_steps * h_s * 1000:.0f} ms" if shared else "ARX, order and dead time " + ", ".join(
                 f"{AXES[ax]} {m.order} / {m.delay_steps * h_s * 1000:.0f} ms" for ax, m in zip(commanded_state.HORIZONTAL, models)))
    say(f"position loop: closed loop on the inner loop identified from the data ({which}): spectral radius "
        + ", ".join(f"{a} {r:.5f}" for a, r in radii.items()) + " (< 1: stable)")
    return radii

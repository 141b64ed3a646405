"""What a loop's approximators contain: the variables of the augmented state, the monomials, the initial actor.

The bases are polynomials (:class:`~ddpi_mav.learn.PolynomialBasis`) in the variables a loop's data
determine (:func:`active_variables`), embedded in the full augmented state (:func:`basis_exponents`);
policy iteration starts from the behaviour policy's PD law (:func:`pd_initial_weights`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.learn.basis import PolynomialBasis
from ddpi_mav.quad.loops import LOOP_NAMES, POSITION_TRANSLATION_VARS

FloatArray = NDArray[np.float64]
#: a reference variable spanning less than this over all data is constant: dropped from the bases
CONSTANT_SPAN = 1e-9


def active_variables(loop: str, X_all: FloatArray, variables: tuple[int, ...] | None = None) -> tuple[list[int], dict[str, str]]:
    """Indices of the augmented state the bases use, and the excluded ones with the reason.

    Error variables always enter. Reference variables are dropped when they are constant on
    the data (e.g. a yaw reference held at 0: such a term is a bias no window can tell apart)
    and, for the position loop, the reference POSITIONS (the plant is translation invariant;
    the reference velocity carries the feed-forward, so the law works wherever the path is).
    """
    names = LOOP_NAMES[loop][0]
    n = len(names) // 2
    variables = tuple(range(2 * n)) if variables is None else variables
    active, excluded = [], {}
    for j in variables:
        if j < n:
            active.append(j)
        elif loop == "position" and j in POSITION_TRANSLATION_VARS:
            excluded[names[j]] = "reference position (the plant is translation invariant)"
        elif np.ptp(X_all[:, j]) <= CONSTANT_SPAN:
            excluded[names[j]] = f"constant on the data ({X_all[0, j]:.6g})"
        else:
            active.append(j)
    return active, excluded


def basis_exponents(active: list[int], degrees: tuple[int, ...], width: int) -> NDArray[np.int64]:
    """Exponents (n_features, width) of every monomial of the given degrees in the ``active`` variables.

    The order is :class:`~ddpi_mav.learn.PolynomialBasis`'s on the active variables.
    """
    sub = PolynomialBasis(len(active), degrees).exponents
    out = np.zeros((sub.shape[0], width), dtype=np.int64)
    out[:, list(active)] = sub
    return out


def pd_initial_weights(actor_exponents: NDArray[np.int64], kp: ArrayLike, kd: ArrayLike, axes: tuple[int, ...]) -> FloatArray:
    """Actor weights (n_features, len(axes)) of the PD law ``u_i = -kp_i e_value_i - kd_i e_rate_i``."""
    W = np.zeros((actor_exponents.shape[0], len(axes)))
    kp, kd = np.broadcast_to(np.asarray(kp, float), (3,)), np.broadcast_to(np.asarray(kd, float), (3,))
    for col, axis in enumerate(axes):
        for var, gain in ((2 * axis, kp[axis]), (2 * axis + 1, kd[axis])):
            unit = np.zeros(actor_exponents.shape[1], dtype=np.int64)
            unit[var] = 1
            hit = np.flatnonzero(np.all(actor_exponents == unit, axis=1))
            if hit.size:
                W[hit[0], col] = -gain
    return W

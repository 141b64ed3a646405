"""One iteration's least squares: column-scaled, truncated-SVD solve and its identifiability checks (no I/O).

``min ||Rm T[:, :p] theta - Rm T[:, p]||`` with ``Rm`` the compressed moment factor
(:mod:`ddpi_mav.learn.estimators`) and ``T`` the iteration's map
(:meth:`~ddpi_mav.learn.layout.MomentLayout.design_map`). Columns are scaled to unit norm; scaled
singular values below ``rank_rtol`` times the largest are undetermined and the solution has no
component along them (minimum norm). :func:`policy_effect` says whether such directions change the
policy on the data, :func:`undetermined_columns` which unknowns they involve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import svd

FloatArray = NDArray[np.float64]

#: a weight whose (scaled) null-space component exceeds this is reported as undetermined
UNDETERMINED_COMPONENT = 1e-3


@dataclass
class Solution:
    """Solution of one iteration: unknowns, relative residual, rank and conditions, null space."""

    theta: FloatArray
    residual: float
    rank: int
    condition: float
    condition_full: float
    null_scaled: FloatArray  # (p, d) orthonormal null directions in column-scaled coordinates
    scale: FloatArray  # (p,) column norms used for scaling


def _svd(A: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    try:
        return svd(A, full_matrices=False, check_finite=False, lapack_driver="gesdd")
    except np.linalg.LinAlgError:  # divide and conquer rarely fails; the QR-iteration driver does not
        return svd(A, full_matrices=False, check_finite=False, lapack_driver="gesvd")


def solve(Rm: FloatArray, T: FloatArray, rank_rtol: float) -> Solution:
    """Column-scaled, truncated-SVD least squares of ``min ||Rm T[:, :p] theta - Rm T[:, p]||``."""
    if Rm.shape[0] < T.shape[1] - 1:  # fewer (instrument) rows than unknowns: zero rows keep the null space in the SVD
        Rm = np.vstack([Rm, np.zeros((T.shape[1] - 1 - Rm.shape[0], Rm.shape[1]))])
    A = Rm @ T[:, :-1]
    b = Rm @ T[:, -1]
    norms = np.linalg.norm(A, axis=0)
    zero = norms <= 1e-14 * max(float(norms.max()), 1e-300)
    scale = np.where(zero, 1.0, norms)
    As = np.where(zero, 0.0, A / scale)
    U, s, Vt = _svd(As)
    rank = int(np.sum(s > rank_rtol * s[0])) if s[0] > 0 else 0
    coef = (U[:, :rank].T @ b) / s[:rank]
    theta = (Vt[:rank].T @ coef) / scale
    b_norm = float(np.linalg.norm(b))
    residual = float(np.linalg.norm(A @ theta - b)) / (b_norm if b_norm > 0 else 1.0)
    condition = float(s[0] / s[rank - 1]) if rank else float("inf")
    condition_full = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    return Solution(theta, residual, rank, condition, condition_full, Vt[rank:].T, scale)


def policy_effect(sol: Solution, G: FloatArray, l_phi: int, m: int) -> float:
    """Largest change of the policy on the data along an undetermined direction.

    For actor directions ``dW`` in the null space, the ratio ``int |dW' psi|^2 / sum_a G_aa |dW_a|^2``
    (``G = int psi psi'`` over the data): ~0 when the direction only mixes basis terms that are
    dependent on the data (harmless), O(1) when the data leave the policy itself undetermined.
    """
    n_actor = G.shape[0] * m
    Z = sol.null_scaled[l_phi : l_phi + n_actor]
    if Z.size == 0:
        return 0.0
    _, sig, Vt = np.linalg.svd(Z, full_matrices=False)
    keep = sig > 1e-6
    if not np.any(keep):
        return 0.0
    theta = (Z @ Vt[keep].T) / sol.scale[l_phi : l_phi + n_actor, None]
    Wd = theta.reshape(G.shape[0], m, -1)
    A_e = np.einsum("ajd,ab,bje->de", Wd, G, Wd)
    B_e = np.einsum("ajd,a,aje->de", Wd, np.diag(G), Wd)
    w, V = np.linalg.eigh(B_e)
    ok = w > 1e-12 * max(float(w.max()), 0.0)
    if not np.any(ok) or w.max() <= 0:
        return 0.0
    Vk = V[:, ok] / np.sqrt(w[ok])
    return float(max(np.linalg.eigvalsh(Vk.T @ A_e @ Vk).max(), 0.0))


def undetermined_columns(sol: Solution) -> list[int]:
    """Unknowns with a (scaled) component above ``UNDETERMINED_COMPONENT`` along an undetermined direction."""
    if sol.null_scaled.size == 0:
        return []
    return [int(j) for j in np.flatnonzero(np.linalg.norm(sol.null_scaled, axis=1) > UNDETERMINED_COMPONENT)]

"""Compressing the stacked moment matrix once per dataset: ordinary and instrumental-variable least squares.

Every iteration's least-squares problem is ``min || F (M T theta - M t) ||`` for a fixed factor ``F``
applied to the stacked moment matrix ``M`` (windows x moments) and the iteration's map ``T``
(:meth:`~ddpi_mav.learn.moments.MomentLayout.design_map`). Only the small matrix ``C = F M`` is kept:

- ``"ols"``: ``C = R``, the triangular factor of ``M = Q R`` (``Q' M``: plain least squares).
- ``"iv"``: two-stage least squares with instruments ``Z`` (one row per window, correlated with the
  signal, independent of the measurement noise inside the window): ``C = U_r' Q_z' M``, the
  projection of ``M`` on the determined part of the range of ``Z``. One streaming QR of ``[Z | M]``
  gives ``Q_z' M`` as its upper-right block (no normal equations); the SVD of the column-scaled
  ``R_zz`` gives its numerical rank ``r`` and ``U_r``. The iteration then minimises
  ``|| P_Z (Lambda theta - Upsilon) ||``, which is consistent when ``E[Z' noise] = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dgeqrt, dtpqrt

FloatArray = NDArray[np.float64]

#: estimator names accepted by :class:`~ddpi_mav.learn.trainer.PolicyIterationTrainer`
ESTIMATORS = ("ols", "iv")
#: column-scaled singular values of the instruments below this fraction of the largest are dropped
INSTRUMENT_RTOL = 1e-10


class StreamingQR:
    """Upper-triangular factor of a tall matrix fed in row blocks (tall-skinny Householder QR).

    Every block is folded into the square factor by ``dtpqrt`` (triangle on top of a rectangle: the
    factor is not refactored, only the new rows are annihilated); while fewer rows than columns have
    come, they are stacked and factored by ``dgeqrt`` (the factor keeps exact zero rows). Pass
    blocks in Fortran order to avoid a copy.
    """

    def __init__(self, n_cols: int) -> None:
        self.R = np.zeros((0, n_cols), order="F")

    def add(self, rows: FloatArray, overwrite: bool = False) -> None:
        """Fold the rows (k, n_cols) into the factor; ``overwrite`` lets LAPACK work in ``rows``."""
        if not rows.shape[0]:
            return
        n = rows.shape[1]
        nb = max(1, min(32, n))
        if self.R.shape[0] == 0 and rows.shape[0] >= n:
            self.R = np.zeros((n, n), order="F")  # a zero triangle on top: the same QR as the block's own
        if self.R.shape[0] < n:
            stacked = np.asfortranarray(np.vstack([self.R, rows]))
            factored, _, info = dgeqrt(min(nb, stacked.shape[0]), stacked, overwrite_a=1)  # compact-WY Householder QR
            self.R = np.asfortranarray(np.triu(factored[:n]))
        else:
            block = np.asfortranarray(rows)
            self.R, _, _, info = dtpqrt(0, nb, self.R, block, overwrite_a=1, overwrite_b=int(overwrite or block is not rows))
        if info != 0:
            raise RuntimeError(f"LAPACK QR failed (info {info})")

    def factor(self) -> FloatArray:
        n = self.R.shape[1]
        out = np.zeros((n, n))
        out[: self.R.shape[0]] = np.triu(self.R)
        return out


@dataclass(frozen=True)
class InstrumentSummary:
    """What the instruments determine: rank of the column-scaled instruments and their condition."""

    n_instruments: int
    rank: int
    condition: float


class InstrumentedQR:
    """Streams window rows of instruments ``Z`` and moments ``M``; gives ``C = U_r' Q_z' M`` (2SLS factor)."""

    def __init__(self, n_instruments: int, n_moments: int) -> None:
        self.n_z = n_instruments
        self.qr = StreamingQR(n_instruments + n_moments)

    def add(self, ZM: FloatArray, overwrite: bool = False) -> None:
        """Fold window rows ``[Z | M]`` (k, n_instruments + n_moments) into the factor."""
        self.qr.add(ZM, overwrite)

    def factor(self, rtol: float = INSTRUMENT_RTOL) -> tuple[FloatArray, InstrumentSummary]:
        """The projected moment factor (r, n_moments) and the instruments' rank and scaled condition."""
        R = self.qr.factor()
        Rzz, Rzm = R[: self.n_z, : self.n_z], R[: self.n_z, self.n_z :]
        norms = np.linalg.norm(Rzz, axis=0)  # column norms of Z
        scale = np.where(norms > 0, norms, 1.0)
        U, s, _ = np.linalg.svd(Rzz / scale, full_matrices=False)
        rank = int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0
        condition = float(s[0] / s[rank - 1]) if rank else float("inf")
        return U[:, :rank].T @ Rzm, InstrumentSummary(self.n_z, rank, condition)

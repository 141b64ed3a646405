"""Model-based answers for linear plants: the discounted LQR and the seed's lambda bound.

These need a model (A, B); the learner never uses them. They give the reference the learned
weights are compared with (examples, tests, benchmarks) and the stability check of ALGORITHM §4.4.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_continuous_are, sqrtm

from ddpi_mav.errors import ConfigError

FloatArray = NDArray[np.float64]


def discounted_lqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, discount: float) -> tuple[FloatArray, FloatArray]:
    """Gain ``K`` (u = -K x) and value matrix ``P`` (V = x' P x) of the discounted LQR.

    Solves ``A'P + PA - discount P - P B R^-1 B' P + Q = 0`` as the ordinary ARE of
    ``(A - discount/2 I, B, Q, R)``; ``K = R^-1 B' P``.
    """
    A, B = np.atleast_2d(np.asarray(A, dtype=float)), np.asarray(B, dtype=float)
    B = B.reshape(-1, 1) if B.ndim == 1 else B
    Q, R = np.atleast_2d(np.asarray(Q, dtype=float)), np.atleast_2d(np.asarray(R, dtype=float))
    n, m = B.shape
    if A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise ConfigError(f"inconsistent shapes A {A.shape}, B {B.shape}, Q {Q.shape}, R {R.shape}")
    try:
        P = solve_continuous_are(A - 0.5 * discount * np.eye(n), B, Q, R)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ConfigError(f"the discounted ARE has no stabilising solution (discount {discount}): {error}") from error
    P = 0.5 * (P + P.T)
    return np.linalg.solve(R, B.T @ P), P


def tracking_system(A: ArrayLike, B: ArrayLike, Ad: ArrayLike, Q_e: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Augmented tracking model on ``X = [e; x_d]`` for ``xdot = A x + B u``, ``x_d dot = Ad x_d``.

    ``edot = A e + (A - Ad) x_d + B u``; returns ``(A_aug, B_aug, Q_aug = blkdiag(Q_e, 0))``.
    """
    A, Ad, Q_e = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (A, Ad, Q_e))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    Z = np.zeros((n, n))
    A_aug = np.block([[A, A - Ad], [Z, Ad]])
    B_aug = np.vstack([B, np.zeros_like(B)])
    Q_aug = np.block([[Q_e, Z], [Z, Z]])
    return A_aug, B_aug, Q_aug


def lambda_bound(B1: ArrayLike, R: ArrayLike, Q_e: ArrayLike) -> float:
    """Seed appendix 3: the tracking error is locally asymptotically stable for
    ``lambda <= 2 || (B1 R^-1 B1' Q_e)^(1/2) ||`` (2-norm); 20 for the linear example."""
    B1 = np.asarray(B1, dtype=float)
    B1 = B1.reshape(-1, 1) if B1.ndim == 1 else B1
    M = B1 @ np.linalg.solve(np.atleast_2d(R), B1.T) @ np.atleast_2d(Q_e)
    with warnings.catch_warnings():  # B1 R^-1 B1' Q_e is singular whenever m < n; sqrtm still works
        warnings.simplefilter("ignore")
        root = np.real(sqrtm(M))
    if not np.allclose(root @ root, M, rtol=1e-8, atol=1e-10 * max(1.0, float(np.abs(M).max()))):
        raise ConfigError("B1 R^-1 B1' Q_e has no square root; the lambda bound is not defined")
    return float(2.0 * np.linalg.norm(root, 2))

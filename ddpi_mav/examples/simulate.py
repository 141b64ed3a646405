"""Simulating the plants: zero-order-hold data collection and continuous closed loops (scipy)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.linalg import expm

FloatArray = NDArray[np.float64]
#: behaviour controller: (k, t_k, x_k) -> u_k (m,), held on [t_k, t_{k+1})
Controller = Callable[[int, float, FloatArray], FloatArray]


def expm_batch(M: FloatArray, order: int = 14) -> FloatArray:
    """Matrix exponentials of a batch (N, n, n): scaling and squaring with a Taylor series.

    Each matrix is scaled to norm <= 0.5, where the order-14 series is exact to rounding
    (0.5^15 / 15! ~ 2e-17), then squared back. Agrees with :func:`scipy.linalg.expm`.
    """
    norms = np.abs(M).sum(axis=1).max(axis=1)  # 1-norm of each matrix
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    out = np.empty_like(M)
    for s in np.unique(squarings):
        idx = np.flatnonzero(squarings == s)
        A = M[idx] / (2.0**s)
        term = np.broadcast_to(np.eye(M.shape[1]), A.shape).copy()
        E = term.copy()
        for k in range(1, order + 1):
            term = term @ A / k
            E += term
        for _ in range(int(s)):
            E = E @ E
        out[idx] = E
    return out


def zoh_linear(A: FloatArray, B: FloatArray, x0: FloatArray, t: FloatArray, controller: Controller) -> tuple[FloatArray, FloatArray]:
    """Exact sampled-data simulation of ``xdot = A x + B u`` with u held between samples.

    The transition over each (possibly jittered) interval is ``expm([[A, B], [0, 0]] h)``
    (scipy's expm when the spacing is uniform). Returns states x (N, n) at the sample times and
    the held inputs u (N-1, m).
    """
    n, m = B.shape
    h = np.diff(t)
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    if np.ptp(h) <= 1e-9 * h.mean():  # uniform up to the rounding of the time stamps
        E = np.broadcast_to(expm(M * h[0]), (len(h), n + m, n + m))
    else:
        E = expm_batch(M[None] * h[:, None, None])
    Phi, Gam = E[:, :n, :n], E[:, :n, n:]
    x = np.empty((len(t), n))
    u = np.empty((len(h), m))
    x[0] = x0
    for k in range(len(h)):
        u[k] = controller(k, t[k], x[k])
        x[k + 1] = Phi[k] @ x[k] + Gam[k] @ u[k]
    return x, u


def zoh_nonlinear(
    rhs: Callable[[Sequence[float], float], Sequence[float]], x0: FloatArray, t: FloatArray,
    controller: Controller, substeps: int = 4,
) -> tuple[FloatArray, FloatArray]:
    """Sampled-data simulation of a single-input plant ``xdot = rhs(x, u)``, u held between samples.

    ``rhs`` works on plain floats (fast for small plants). Each hold interval is integrated by
    ``substeps`` classical RK4 steps: the vector field is smooth inside an interval, so the
    error is O((h / substeps)^4) per interval (~1e-12 at 100 Hz for the seed's plant).
    Returns states x (N, n) at the sample times and the held inputs u (N-1, 1).
    """
    n = len(x0)
    x = np.empty((len(t), n))
    u = np.empty((len(t) - 1, 1))
    x[0] = x0
    s = [float(v) for v in x0]
    for k in range(len(t) - 1):
        uk = float(np.asarray(controller(k, t[k], x[k])).reshape(-1)[0])
        u[k, 0] = uk
        dt = float(t[k + 1] - t[k]) / substeps
        for _ in range(substeps):
            k1 = rhs(s, uk)
            k2 = rhs([a + 0.5 * dt * b for a, b in zip(s, k1)], uk)
            k3 = rhs([a + 0.5 * dt * b for a, b in zip(s, k2)], uk)
            k4 = rhs([a + dt * b for a, b in zip(s, k3)], uk)
            s = [a + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        x[k + 1] = s
    return x, u


def closed_loop(
    f: Callable[[FloatArray], FloatArray], g: Callable[[FloatArray], FloatArray],
    policy: Callable[[FloatArray], FloatArray], reference: Callable[[FloatArray], FloatArray],
    x0: FloatArray, t_eval: FloatArray, diverged: float = 10.0,
) -> FloatArray:
    """Continuous closed loop ``u = policy([x - x_d, x_d])`` on the true plant; states x (N, n) at t_eval.

    A loop that diverges (``|x| > diverged``) is stopped there and its last state repeated, so a bad
    law costs a large error, not an endless integration.
    """

    def rhs(tau: float, x: FloatArray) -> FloatArray:
        xd = reference(np.array([tau]))[0]
        u = np.asarray(policy(np.concatenate([x - xd, xd])[None, :])).reshape(-1)
        return f(x) + g(x) * u[0] if u.size == 1 else f(x) + g(x) @ u

    def escape(_tau: float, x: FloatArray) -> float:
        return float(np.linalg.norm(x)) - diverged

    escape.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), x0, t_eval=t_eval, method="DOP853", rtol=1e-10, atol=1e-12,
                    events=escape)
    if not sol.success:
        raise RuntimeError(f"closed-loop simulation failed: {sol.message}")
    out = np.empty((len(t_eval), len(x0)))
    n = sol.y.shape[1]
    out[:n] = sol.y.T
    out[n:] = sol.y_events[0][0] if sol.status == 1 else sol.y.T[-1]
    return out

"""Run the seed's examples end to end: simulate, sample, learn from the samples only, compare.

Both runners return plain dicts (JSON-ready: floats, lists) so the CLI and the tools can print
or serialise them. The model enters only through the simulation and the reference answers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import expm

from ddpi_mav.examples.plants import LinearExample, NonlinearExample
from ddpi_mav.examples.signals import SumOfSines, measurement_noise, sample_times
from ddpi_mav.examples.simulate import closed_loop, zoh_linear, zoh_nonlinear
from ddpi_mav.learn import (PolicyIterationTrainer, PolynomialBasis, Trajectory, discounted_lqr, lambda_bound,
                            linear_gain, quadratic_matrix, tracking_system)

#: behaviour policy: PD on the tracking error plus a sum of sines (20 sines, |w| <= 20 rad/s)
KP, KD = 10.0, 5.0
N_SINES, SINE_AMPLITUDE, OMEGA_MAX = 20, 1.0, 20.0
VAR_NAMES = ["e1", "e2", "xd1", "xd2"]


#: default estimator settings per estimator (the trainer's hyper-parameters; see docs/estimators.md)
ESTIMATOR_DEFAULTS: dict[str, dict[str, Any]] = {"ols": {}, "iv": {"window_samples": 20, "stride_samples": 1}}


def _collect(rate_hz: float, jitter: float, duration_s: float, seed: int, amplitude: float, reference,
             simulate, meas_noise: tuple[float, float] = (0.0, 0.0)) -> Trajectory:
    """Behaviour data: u_k = -KP e1 - KD e2 + exploration(t_k), held until the next sample.

    ``meas_noise`` (position-like, velocity-like) adds white measurement noise to the logged states
    only, sigma relative to each state's RMS (the behaviour controller saw the true state).
    """
    t = sample_times(duration_s, rate_hz, jitter, seed)
    xd = reference(t)
    noise = SumOfSines.random(N_SINES, amplitude, OMEGA_MAX, 1, seed + 1)(t)[:, 0]

    def controller(k: int, _t: float, x: np.ndarray) -> np.ndarray:
        e = x - xd[k]
        return np.array([-KP * e[0] - KD * e[1] + noise[k]])

    x, u = simulate(t, controller)
    if any(meas_noise):
        x = x + measurement_noise(x, meas_noise, seed + 2)
    return Trajectory(t, np.hstack([x - xd, xd]), u)


def _trainer(critic: PolynomialBasis, actor: PolynomialBasis, q_e: float, lam: float, rate_hz: float,
             estimator: str = "ols", window_samples: int | None = None, stride_samples: int | None = None,
             ) -> PolicyIterationTrainer:
    """The trainer; windows and stride in sample intervals at ``rate_hz`` (None: the estimator's default)."""
    Q = np.zeros((4, 4))
    Q[:2, :2] = q_e * np.eye(2)
    W0 = np.zeros((actor.n_features, 1))
    W0[0, 0], W0[1, 0] = -KP, -KD  # the actor's first terms are e1, e2
    defaults = ESTIMATOR_DEFAULTS[estimator]
    window = window_samples if window_samples is not None else defaults.get("window_samples")
    stride = stride_samples if stride_samples is not None else defaults.get("stride_samples")
    return PolicyIterationTrainer(Q, np.eye(1), lam, critic, actor, W0, tol=1e-10, max_iter=100, var_names=VAR_NAMES,
                                  window_s=None if window is None else window / rate_hz,
                                  stride_s=None if stride is None else stride / rate_hz, estimator=estimator)


def _summary(trainer: PolicyIterationTrainer, traj: Trajectory, settings: dict[str, Any]) -> dict[str, Any]:
    d = trainer.diagnostics_
    return {
        **settings, "samples": traj.n_samples, "iterations": trainer.n_iter_, "converged": bool(trainer.converged_),
        "stop_reason": trainer.stop_reason_,
        "history": [{"iteration": h["iteration"], "weight_change": h["weight_change"], "residual": h["residual"]}
                    for h in trainer.history_],
        "diagnostics": {k: d[k] for k in ("windows", "unknowns", "rank", "condition", "undetermined_terms", "excitation",
                                          "estimator", "window_samples", "stride_samples")},
    }


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def linear_tracking(K: np.ndarray, ex: LinearExample, t_end_s: float = 20.0, dt_s: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Exact closed loop ``u = -K X`` of the linear example from ``x0``; returns (t, e (N, 2))."""
    A_aug, B_aug, _ = tracking_system(ex.A, ex.B, ex.Ad, np.eye(2))
    step = expm((A_aug - B_aug @ K) * dt_s)
    xd0 = ex.reference(np.zeros(1))[0]
    X = np.empty((int(round(t_end_s / dt_s)) + 1, 4))
    X[0] = np.concatenate([ex.x0 - xd0, xd0])
    for k in range(1, len(X)):
        X[k] = step @ X[k - 1]
    return np.arange(len(X)) * dt_s, X[:, :2]


def run_linear(rate_hz: float = 1000.0, jitter: float = 0.0, lam: float = 0.01, duration_s: float = 20.0,
               seed: int = 0, exploration: float = SINE_AMPLITUDE, settle_s: float = 10.0,
               noise_pos: float = 0.0, noise_vel: float = 0.0, **estimator: Any) -> dict[str, Any]:
    """Seed §2.3.1 with the ALGORITHM §4.1 settings: learned vs discounted-ARE P and K, errors, tracking.

    ``exploration`` is the amplitude of each of the 20 sines; 0 makes the trainer refuse the data.
    ``noise_pos`` / ``noise_vel``: measurement noise on the logged x1 / x2 relative to their RMS.
    ``estimator`` keywords: ``estimator`` ("ols" | "iv"), ``window_samples``, ``stride_samples``.
    """
    ex = LinearExample()
    traj = _collect(rate_hz, jitter, duration_s, seed, exploration, ex.reference,
                    lambda t, c: zoh_linear(ex.A, ex.B, ex.x0, t, c), (noise_pos, noise_vel))
    critic, actor = PolynomialBasis(4, (2,)), PolynomialBasis(4, (1,))
    trainer = _trainer(critic, actor, ex.q_e, lam, rate_hz, **estimator).fit(traj)
    A_aug, B_aug, Q_aug = tracking_system(ex.A, ex.B, ex.Ad, ex.q_e * np.eye(2))
    K_star, P_star = discounted_lqr(A_aug, B_aug, Q_aug, ex.r * np.eye(1), lam)
    P = quadratic_matrix(critic, trainer.critic_weights_)
    K = linear_gain(actor, trainer.actor_weights_)
    t, e = linear_tracking(K, ex)
    _, e_star = linear_tracking(K_star, ex)
    after = t >= settle_s
    out = _summary(trainer, traj, {"example": "linear", "rate_hz": rate_hz, "jitter": jitter, "lambda": lam,
                                   "duration_s": duration_s, "seed": seed, "exploration": exploration,
                                   "noise_pos": noise_pos, "noise_vel": noise_vel})
    out.update({
        "P_learned": P.tolist(), "P_model": P_star.tolist(), "K_learned": K.tolist(), "K_model": K_star.tolist(),
        "errors": {"K": _rel(K, K_star), "K_feedback": _rel(K[:, :2], K_star[:, :2]),
                   "P": _rel(P, P_star), "P_feedback": _rel(P[:2, :2], P_star[:2, :2]),
                   "P_error_rows": _rel(P[:2], P_star[:2])},
        "tracking": {"settle_s": settle_s, "e1_bound_learned": float(np.abs(e[after, 0]).max()),
                     "e1_bound_model": float(np.abs(e_star[after, 0]).max())},
        "lambda_bound": lambda_bound(ex.B, ex.r * np.eye(1), ex.q_e * np.eye(2)),
    })
    return out


def nonlinear_critic() -> PolynomialBasis:
    """Quadratic, cubic and quartic monomials of X (65 terms; the seed used 18 of them)."""
    return PolynomialBasis(4, (2, 3, 4))


def run_nonlinear(rate_hz: float = 100.0, jitter: float = 0.0, lam: float = 0.01, duration_s: float = 20.0,
                  seed: int = 0, exploration: float = SINE_AMPLITUDE, t_end_s: float = 12.0,
                  settle_s: float = 4.0, noise_pos: float = 0.0, noise_vel: float = 0.0,
                  **estimator: Any) -> dict[str, Any]:
    """Seed §2.3.2: learn, then fly the learned policy on the true plant from the seed's initial state.

    Noise and ``estimator`` keywords as :func:`run_linear`.
    """
    ex = NonlinearExample()
    traj = _collect(rate_hz, jitter, duration_s, seed, exploration, ex.reference,
                    lambda t, c: zoh_nonlinear(ex.rhs, ex.x0, t, c), (noise_pos, noise_vel))
    critic, actor = nonlinear_critic(), PolynomialBasis(4, (1, 2, 3))
    trainer = _trainer(critic, actor, ex.q_e, lam, rate_hz, **estimator).fit(traj)
    t = np.linspace(0.0, t_end_s, int(round(t_end_s * 10)) + 1)
    e = np.linalg.norm(closed_loop(ex.f, ex.g, trainer.policy, ex.reference, ex.x0, t) - ex.reference(t), axis=1)
    pd = lambda X: -KP * X[:, :1] - KD * X[:, 1:2]  # noqa: E731  the behaviour policy without exploration
    e_pd = np.linalg.norm(closed_loop(ex.f, ex.g, pd, ex.reference, ex.x0, t) - ex.reference(t), axis=1)
    out = _summary(trainer, traj, {"example": "nonlinear", "rate_hz": rate_hz, "jitter": jitter, "lambda": lam,
                                   "duration_s": duration_s, "seed": seed, "exploration": exploration,
                                   "noise_pos": noise_pos, "noise_vel": noise_vel})
    out.update({
        "feedback_gain_on_reference": effective_gain(trainer, ex).tolist(),
        "tracking": {"t_s": t[::10].tolist(), "e_norm_learned": e[::10].tolist(), "e_norm_pd": e_pd[::10].tolist(),
                     "settle_s": settle_s, "max_e_after_settle_learned": float(e[t >= settle_s].max()),
                     "max_e_after_settle_pd": float(e_pd[t >= settle_s].max())},
    })
    return out


def effective_gain(trainer: PolicyIterationTrainer, ex: NonlinearExample, n: int = 64, delta: float = 1e-5) -> np.ndarray:
    """Mean over one reference period of ``-du/de`` at ``e = 0`` (the feedback the learned law applies)."""
    xd = ex.reference(np.linspace(0.0, 2 * np.pi, n, endpoint=False))
    gains = []
    for j in range(2):
        step = np.zeros(4)
        step[j] = delta
        X0 = np.hstack([np.zeros((n, 2)), xd])
        gains.append(-(trainer.policy(X0 + step) - trainer.policy(X0 - step))[:, 0] / (2 * delta))
    return np.mean(np.array(gains), axis=1)

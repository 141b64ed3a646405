"""Benchmark the policy-iteration trainer on a quadrotor-sized tracking loop.

A 12-state tracking problem (three axes of ``pdd = u - 0.1 v``, ``X = [e_p; x_pd]``, quadratic
critic on 12 variables = 78 terms, linear actor 12 terms x 3 inputs) recorded at 250 Hz for
10 minutes (150 000 samples) under a PD behaviour policy with sum-of-sines exploration. Prints
the fit time, the time per iteration for two log lengths, the peak traced memory of a fit, and
the instrumental-variable estimator's fit and time per iteration on both logs, and
the same fit done the straightforward way (all window integrals recomputed by quadrature and a
full-size least-squares solve every iteration) with the ratio of the two times and the largest
difference between their answers (actor weights, feedback gains, critic weights).

Run: ``python tools/bench_train.py [--duration-s 600] [--rate-hz 250]``
(BLAS threads default to 1 when run as a script, for repeatable timings on a shared machine).
"""

from __future__ import annotations

import os

if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import resource
import time
import tracemalloc
from typing import Any

import numpy as np

from ddpi_mav.examples.signals import SumOfSines, sample_times
from ddpi_mav.examples.simulate import zoh_linear
from ddpi_mav.learn import PolicyIterationTrainer, PolynomialBasis, Trajectory, discounted_lqr, linear_gain, tracking_system

DRAG = 0.1
OMEGA = (0.5, 0.5, 0.2)  # reference oscillator per axis, rad/s
AMPLITUDE = (2.0, 2.0, 0.5)
PHASE = (0.0, np.pi / 2, 0.0)
KP, KD, LAM, Q_E = 2.0, 3.0, 0.01, 100.0


def loop_model() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plant (A, B) on ``[pn, vn, pe, ve, pd, vd]`` and the reference exosystem Ad (model only)."""
    A, B, Ad = np.zeros((6, 6)), np.zeros((6, 3)), np.zeros((6, 6))
    for i, w in enumerate(OMEGA):
        A[2 * i, 2 * i + 1], A[2 * i + 1, 2 * i + 1], B[2 * i + 1, i] = 1.0, -DRAG, 1.0
        Ad[2 * i, 2 * i + 1], Ad[2 * i + 1, 2 * i] = 1.0, -(w**2)
    return A, B, Ad


def reference(t: np.ndarray) -> np.ndarray:
    cols = []
    for a, w, p in zip(AMPLITUDE, OMEGA, PHASE):
        cols += [a * np.sin(w * t + p), a * w * np.cos(w * t + p)]
    return np.stack(cols, axis=1)


def initial_weights() -> np.ndarray:
    W0 = np.zeros((12, 3))
    for i in range(3):
        W0[2 * i, i], W0[2 * i + 1, i] = -KP, -KD
    return W0


def make_data(duration_s: float, rate_hz: float, seed: int = 0) -> Trajectory:
    """Simulated log of the loop under PD + exploration (exact zero-order-hold sampling)."""
    A, B, _ = loop_model()
    t = sample_times(duration_s, rate_hz, 0.0, seed)
    xd = reference(t)
    noise = SumOfSines.random(20, 0.3, 20.0, 3, seed + 1)(t)
    W0 = initial_weights()

    def controller(k: int, _t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x - xd[k], xd[k]]) @ W0 + noise[k]

    x, u = zoh_linear(A, B, xd[0] + 0.1, t, controller)
    return Trajectory(t, np.hstack([x - xd, xd]), u)


def _setup() -> tuple[np.ndarray, np.ndarray, PolynomialBasis, PolynomialBasis]:
    Q = np.zeros((12, 12))
    Q[:6, :6] = Q_E * np.eye(6)
    return Q, np.eye(3), PolynomialBasis(12, (2,)), PolynomialBasis(12, (1,))


def fit_timed(traj: Trajectory, window_s: float, **estimator: Any) -> tuple[PolicyIterationTrainer, float, float]:
    """Fit; returns (trainer, total seconds, seconds per iteration from the iteration callbacks)."""
    Q, R, critic, actor = _setup()
    stamps: list[float] = []
    trainer = PolicyIterationTrainer(Q, R, LAM, critic, actor, initial_weights(), window_s=window_s,
                                     on_iteration=lambda *_: stamps.append(time.perf_counter()), **estimator)
    t0 = time.perf_counter()
    trainer.fit(traj)
    total = time.perf_counter() - t0
    per_iter = (stamps[-1] - stamps[0]) / (len(stamps) - 1) if len(stamps) > 1 else total
    return trainer, total, per_iter


def naive_fit(traj: Trajectory, window_s: float, n_iter: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The straightforward way: every iteration recomputes all window integrals by quadrature and
    solves the full (windows x unknowns) column-scaled least-squares problem. Basis values are
    evaluated once (to favour the naive method). Returns (actor weights, critic weights, seconds)."""
    Q, R, critic, actor = _setup()
    t0 = time.perf_counter()
    X, u, h = traj.X, traj.u_hold, np.diff(traj.t)
    w = max(1, int(round(window_s / float(np.median(h)))))
    starts = np.arange(0, len(h) - w + 1, w)
    phi, psi = critic(X), actor(X)

    def per_interval(values: np.ndarray) -> np.ndarray:  # trapezoid on each hold interval
        return 0.5 * h[:, None] * (values[:-1] + values[1:])

    def window_sum(per: np.ndarray) -> np.ndarray:
        return np.add.reduceat(per[: starts[-1] + w], starts, axis=0)

    W = initial_weights()
    for _ in range(n_iter):
        ui = psi @ W
        target = (psi[:, :, None] * (ui @ R)[:, None, :]).reshape(len(X), -1)  # kron(R u_i(X), psi(X))
        held = (per_interval(psi)[:, :, None] * (u @ R)[:, None, :]).reshape(len(h), -1)  # u held: exact
        Lam = np.hstack([phi[starts + w] - phi[starts] - LAM * window_sum(per_interval(phi)),
                         -2.0 * window_sum(per_interval(target) - held)])
        cost = np.sum((X @ Q) * X, axis=1) + np.sum((ui @ R) * ui, axis=1)
        Ups = -window_sum(per_interval(cost[:, None]))[:, 0]
        scale = np.linalg.norm(Lam, axis=0)
        scale[scale == 0] = 1.0
        theta = np.linalg.lstsq(Lam / scale, Ups, rcond=1e-10)[0] / scale
        W = theta[critic.n_features :].reshape(actor.n_features, 3)
    return W, theta[: critic.n_features], time.perf_counter() - t0


def iv_figures(traj: Trajectory, short: Trajectory, rate_hz: float, window_samples: int = 20) -> dict[str, Any]:
    """The instrumental-variable estimator (windows of ``window_samples`` intervals every interval) on both logs."""
    settings = {"estimator": "iv", "stride_s": 1.0 / rate_hz}
    trainer, fit_s, per_iter = fit_timed(traj, window_samples / rate_hz, **settings)
    _, short_fit_s, short_per_iter = fit_timed(short, window_samples / rate_hz, **settings)
    return {"iv_fit_s": fit_s, "iv_per_iteration_s": per_iter, "iv_short_fit_s": short_fit_s,
            "iv_short_per_iteration_s": short_per_iter, "iv_iterations": trainer.n_iter_,
            "iv_windows": trainer.diagnostics_["windows"], "iv_window_samples": window_samples,
            "iv_feedback_gain_error": _gain_error(trainer)}


def _gain_error(trainer: PolicyIterationTrainer) -> float:
    A, B, Ad = loop_model()
    K_star = discounted_lqr(*tracking_system(A, B, Ad, Q_E * np.eye(6))[:2], _setup()[0], np.eye(3), LAM)[0]
    K = linear_gain(_setup()[3], trainer.actor_weights_)
    return float(np.linalg.norm(K[:, :6] - K_star[:, :6]) / np.linalg.norm(K_star[:, :6]))


def run(duration_s: float = 600.0, rate_hz: float = 250.0, short_duration_s: float | None = None,
        window_s: float = 0.01, naive: bool = True, seed: int = 0, iv: bool = True) -> dict[str, Any]:
    """Benchmark figures (seconds, MB, relative errors) as a dict."""
    short_duration_s = duration_s / 2 if short_duration_s is None else short_duration_s
    traj = make_data(duration_s, rate_hz, seed)
    n_short = int(np.searchsorted(traj.t, short_duration_s, side="right"))
    short = Trajectory(traj.t[:n_short], traj.X[:n_short], traj.u[: n_short - 1])
    cpu0 = time.process_time()
    trainer, fit_s, per_iter = fit_timed(traj, window_s)
    fit_cpu_s = time.process_time() - cpu0
    _, short_fit_s, short_per_iter = fit_timed(short, window_s)
    tracemalloc.start()
    fit_timed(traj, window_s)
    peak_mb = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # data + our fits, before the naive one
    d = trainer.diagnostics_
    out: dict[str, Any] = {
        "samples": traj.n_samples, "short_samples": short.n_samples, "windows": d["windows"],
        "window_samples": d["window_samples"][0], "unknowns": d["unknowns"], "rank": d["rank"],
        "condition": d["condition"], "iterations": trainer.n_iter_, "converged": trainer.converged_,
        "fit_s": fit_s, "per_iteration_s": per_iter, "short_fit_s": short_fit_s,
        "short_per_iteration_s": short_per_iter, "peak_traced_mb": peak_mb,
        "max_rss_mb": rss_mb,
        "feedback_gain_error": _gain_error(trainer),
    }
    if iv:
        out.update(iv_figures(traj, short, rate_hz))
    if naive:
        cpu0 = time.process_time()
        W_naive, w_naive, naive_s = naive_fit(traj, window_s, trainer.n_iter_)
        out["ratio_cpu"] = (time.process_time() - cpu0) / fit_cpu_s  # on a shared machine: CPU time, not waits
        tracemalloc.start()
        naive_fit(traj, window_s, 1)
        out["naive_peak_traced_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        out["naive_fit_s"] = naive_s
        out["ratio"] = naive_s / fit_s
        out.update(_differences(trainer, W_naive, w_naive))
    return out


def _differences(trainer: PolicyIterationTrainer, W_naive: np.ndarray, w_naive: np.ndarray) -> dict[str, float]:
    """Largest difference between the trainer's and the straightforward fit's answers, relative to the largest entry."""
    def rel(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))

    actor = _setup()[3]
    return {"naive_weight_difference": rel(W_naive, trainer.actor_weights_),
            "naive_gain_difference": rel(linear_gain(actor, W_naive), linear_gain(actor, trainer.actor_weights_)),
            "naive_critic_difference": rel(w_naive, trainer.critic_weights_)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=600.0)
    parser.add_argument("--rate-hz", type=float, default=250.0)
    parser.add_argument("--window-s", type=float, default=0.01)
    parser.add_argument("--no-naive", action="store_true", help="skip the straightforward fit")
    parser.add_argument("--no-iv", action="store_true", help="skip the instrumental-variable fits")
    args = parser.parse_args()
    r = run(args.duration_s, args.rate_hz, window_s=args.window_s, naive=not args.no_naive, iv=not args.no_iv)
    print(f"12-state tracking loop: {r['samples']} samples at {args.rate_hz:g} Hz, {r['windows']} windows of "
          f"{r['window_samples']} intervals, {r['unknowns']} unknowns (rank {r['rank']}, scaled condition {r['condition']:.2e})")
    print(f"fit: {r['fit_s']:.3f} s, {r['iterations']} iterations (converged {r['converged']}), "
          f"feedback gain error vs discounted ARE {r['feedback_gain_error']:.2e}")
    print(f"time per iteration: {1e3 * r['per_iteration_s']:.2f} ms ({r['samples']} samples), "
          f"{1e3 * r['short_per_iteration_s']:.2f} ms ({r['short_samples']} samples; fit {r['short_fit_s']:.3f} s)")
    print(f"peak traced memory during a fit: {r['peak_traced_mb']:.1f} MB (process max RSS with the data "
          f"and all fits so far {r['max_rss_mb']:.0f} MB)")
    if "iv_fit_s" in r:
        print(f"instrumental variables ({r['iv_windows']} windows of {r['iv_window_samples']} intervals every interval): "
              f"fit {r['iv_fit_s']:.3f} s, {r['iv_iterations']} iterations, feedback gain error "
              f"{r['iv_feedback_gain_error']:.2e}; time per iteration {1e3 * r['iv_per_iteration_s']:.2f} ms "
              f"({r['samples']} samples), {1e3 * r['iv_short_per_iteration_s']:.2f} ms ({r['short_samples']} samples; "
              f"fit {r['iv_short_fit_s']:.3f} s)")
    if "ratio" in r:
        print(f"straightforward fit (integrals by quadrature every iteration): {r['naive_fit_s']:.3f} s, "
              f"ratio {r['ratio']:.1f}x (process CPU time {r['ratio_cpu']:.1f}x); its peak traced memory "
              f"{r['naive_peak_traced_mb']:.0f} MB")
        print(f"same answer: largest difference relative to the largest entry, actor weights "
              f"{r['naive_weight_difference']:.1e}, feedback gains {r['naive_gain_difference']:.1e}, "
              f"critic weights {r['naive_critic_difference']:.1e}")


if __name__ == "__main__":
    main()

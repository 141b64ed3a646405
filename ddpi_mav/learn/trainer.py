"""Off-policy, discounted policy iteration from recorded data (ALGORITHM §2).

:class:`PolicyIterationTrainer` follows scikit-learn conventions: parameters are stored by
``__init__`` and validated by :meth:`~PolicyIterationTrainer.fit`, learned attributes end in
``_``. Moments are computed and QR-compressed once per dataset (:mod:`ddpi_mav.learn.moments`);
each iteration only maps them to the small least-squares problem of that iteration, scales its
columns and solves it by a truncated SVD (minimum norm along undetermined directions;
:mod:`ddpi_mav.learn.least_squares`). With
``estimator="iv"`` the compressed factor is the moment matrix projected on instruments (lagged
windows), which keeps the estimate consistent under measurement noise on the logged states
(:mod:`ddpi_mav.learn.estimators`, docs/estimators.md); the iteration is the same.

Identifiability: directions the data cannot determine (scaled singular value below
``rank_rtol`` times the largest, i.e. beyond the condition limit) are fine as long as they do
not change the policy on the data (e.g. reference terms obeying exact relations along one
reference). A direction that does change the policy on the data, too few windows, or an input
that is a plain function of the state (no exploration) raise
:class:`~ddpi_mav.errors.InsufficientExcitationError`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import ConfigError, DataError, InsufficientExcitationError
from ddpi_mav.learn.basis import PolynomialBasis
from ddpi_mav.learn.estimators import ESTIMATORS
from ddpi_mav.learn.layout import MomentLayout
from ddpi_mav.learn.least_squares import Solution, policy_effect, solve, undetermined_columns
from ddpi_mav.learn.moments import Moments, compute_moments
from ddpi_mav.learn.trajectory import Trajectory

FloatArray = NDArray[np.float64]
IterationCallback = Callable[[int, float, float], Any]

#: the applied input must not be a function of the state in the actor basis to better than this
MIN_EXCITATION = 1e-6
#: an undetermined direction whose policy change on the data exceeds this fraction is an error
POLICY_EFFECT_LIMIT = 1e-6


def _matrix(name: str, value: ArrayLike, shape: tuple[int, int]) -> FloatArray:
    a = np.atleast_2d(np.asarray(value, dtype=float))
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} must be a finite {shape[0]}x{shape[1]} matrix, got shape {a.shape}")
    if not np.allclose(a, a.T, rtol=1e-10, atol=1e-12 * max(1.0, float(np.abs(a).max()))):
        raise ConfigError(f"{name} must be symmetric")
    return 0.5 * (a + a.T)


class PolicyIterationTrainer:
    """Learn ``V = w' phi(X)`` and ``u = W' psi(X)`` of the discounted optimal control problem from data.

    Parameters
    ----------
    Q : (n, n) state weight on the (augmented) state, e.g. ``blkdiag(Q_e, 0)``.
    R : (m, m) input weight, symmetric positive definite.
    discount : lambda >= 0, 1/s.
    critic, actor : :class:`~ddpi_mav.learn.basis.PolynomialBasis` on the n state variables.
    initial_policy : admissible policy, actor weights (n_actor, m) or a callable ``X (N, n) -> (N, m)``.
    window_s : integration window in seconds (rounded to whole hold intervals at each trajectory's
        median spacing); None = one interval per window.
    stride_s : spacing of window starts in seconds; None = ``window_s`` (non-overlapping).
    tol : stop when ``||W_{i+1} - W_i|| / ||W_{i+1}|| < tol``.
    max_iter : iteration limit.
    patience : plateau rule, stop when the change has not reached a new minimum for this many iterations.
    rank_rtol : scaled singular values below ``rank_rtol * s_max`` are undetermined (condition limit 1/rank_rtol).
    var_names : names of the state variables for diagnostics (default x1..xn).
    on_iteration : optional ``callback(iteration, weight_change, residual)`` after every iteration.
    estimator : ``"ols"`` (default) least squares on the window equations; ``"iv"`` instrumental
        variables (two-stage least squares), consistent when the logged states carry measurement
        noise (errors in variables: ordinary least squares is then biased, also because
        ``E[phi(x + n)] = phi(x) + Sigma`` for a quadratic critic). The instruments of a window are
        the moments of the window of the same length ending ``iv_lag_s`` before it starts (correlated
        with the signal, independent of the noise inside the window when the noise is white over
        ``iv_lag_s``; the noise may also act through the behaviour controller). Use it with long,
        overlapping windows: e.g. ``window_s`` = 10-20 hold intervals and ``stride_s`` = one interval
        (measured on the seed's linear example, docs/estimators.md). Costs per iteration as ``"ols"``.
    iv_lag_s : ``"iv"``: gap between the instrument window's end and the window's start, seconds
        (rounded to hold intervals; None = one interval). Make it longer than the noise's correlation time.
    iv_offset : ``"iv"``: add one unknown, the constant rate at which the noise biases each window
        (its column is the window duration; reported as ``diagnostics_["noise_offset"]``). Along a
        single periodic reference it is confounded with a critic term constant on that reference
        (e.g. the oscillator energy): that term is then reported undetermined, the policy is not affected.

    Attributes (after fit)
    ----------------------
    critic_weights_ : (n_critic,) ``w_V``.
    actor_weights_ : (n_actor, m) ``W_u``; ``u = actor(X) @ actor_weights_``.
    n_iter_, converged_, stop_reason_ : iterations run; True on the relative rule (or a plateau
        below ``sqrt(tol)``); ``"tol" | "plateau" | "max_iter"``.
    history_ : per iteration ``{"iteration", "weight_change", "residual", "rank", "condition"}`` with
        ``residual = ||Lambda theta - Upsilon|| / ||Upsilon||``.
    diagnostics_ : ``windows``, ``unknowns``, ``rank``, ``condition`` (column-scaled, determined
        directions), ``condition_full``, ``undetermined_terms`` (names like ``"V:e1*xd2"``,
        ``"u2:xd1"``), ``excitation`` (per input, the fraction not explained by ``W' psi(X)``),
        ``samples``, ``trajectories``, ``window_samples`` / ``stride_samples`` (per trajectory),
        ``estimator``; for ``"iv"`` also ``instruments``, ``instrument_rank``, ``instrument_condition``,
        ``iv_lag_samples`` (instrument window start, samples before each window) and ``noise_offset``.
    """

    def __init__(
        self, Q: ArrayLike, R: ArrayLike, discount: float, critic: PolynomialBasis, actor: PolynomialBasis,
        initial_policy: ArrayLike | Callable[[FloatArray], FloatArray], window_s: float | None = None,
        stride_s: float | None = None, tol: float = 1e-8, max_iter: int = 50, *, patience: int = 3,
        rank_rtol: float = 1e-10, var_names: Sequence[str] | None = None,
        on_iteration: IterationCallback | None = None, estimator: str = "ols", iv_lag_s: float | None = None,
        iv_offset: bool = True,
    ) -> None:
        self.Q, self.R, self.discount = Q, R, discount
        self.critic, self.actor, self.initial_policy = critic, actor, initial_policy
        self.window_s, self.stride_s, self.tol, self.max_iter = window_s, stride_s, tol, max_iter
        self.patience, self.rank_rtol, self.var_names, self.on_iteration = patience, rank_rtol, var_names, on_iteration
        self.estimator, self.iv_lag_s, self.iv_offset = estimator, iv_lag_s, iv_offset

    # ---------------------------------------------------------------- validation
    def _validate(self, trajectories: Sequence[Trajectory]) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        if not trajectories or not all(isinstance(t, Trajectory) for t in trajectories):
            raise DataError("fit() needs a Trajectory or a non-empty list of Trajectory objects")
        n, m = trajectories[0].n_states, trajectories[0].n_inputs
        for i, tr in enumerate(trajectories):
            if (tr.n_states, tr.n_inputs) != (n, m):
                raise DataError(f"trajectory {i} has {tr.n_states} states / {tr.n_inputs} inputs, trajectory 0 has {n} / {m}")
        for name, basis in (("critic", self.critic), ("actor", self.actor)):
            if getattr(basis, "n_vars", None) != n:
                raise ConfigError(f"{name} basis is on {getattr(basis, 'n_vars', '?')} variables, the data have {n} states")
        Q = _matrix("Q", self.Q, (n, n))
        R = _matrix("R", self.R, (m, m))
        if np.linalg.eigvalsh(R).min() <= 0:
            raise ConfigError("R must be positive definite")
        if not (np.isfinite(self.discount) and self.discount >= 0):
            raise ConfigError(f"discount must be finite and >= 0, got {self.discount}")
        if self.estimator not in ESTIMATORS:
            raise ConfigError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {self.estimator!r}")
        for name, v in (("window_s", self.window_s), ("stride_s", self.stride_s), ("iv_lag_s", self.iv_lag_s)):
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be positive, got {v}")
        if not (self.tol > 0 and int(self.max_iter) >= 1 and int(self.patience) >= 1 and 0 < self.rank_rtol < 1):
            raise ConfigError("tol > 0, max_iter >= 1, patience >= 1 and 0 < rank_rtol < 1 are required")
        if callable(self.initial_policy):
            return Q, R, None
        W0 = np.asarray(self.initial_policy, dtype=float)
        W0 = W0.reshape(-1, 1) if W0.ndim == 1 and m == 1 else W0
        if W0.shape != (self.actor.n_features, m) or not np.all(np.isfinite(W0)):
            raise ConfigError(f"initial_policy weights must be finite, shape ({self.actor.n_features}, {m}), got {W0.shape}")
        return Q, R, W0

    # ---------------------------------------------------------------- fitting
    def fit(self, trajectories: Trajectory | Sequence[Trajectory]) -> PolicyIterationTrainer:
        """Run policy iteration on one trajectory or several (windows never span two)."""
        trajs = [trajectories] if isinstance(trajectories, Trajectory) else list(trajectories)
        Q, R, W = self._validate(trajs)
        u0 = self.initial_policy if W is None else None
        mom = compute_moments(trajs, self.critic, self.actor, Q, R, self.window_s, self.stride_s, u0,
                              self.estimator, self.iv_lag_s)
        lay = mom.layout
        offset = self.estimator == "iv" and bool(self.iv_offset)
        p = lay.n_unknowns + int(offset)
        names = self._unknown_names(lay) + (["noise offset"] if offset else [])
        if mom.n_windows < p:
            raise InsufficientExcitationError(
                f"fewer windows than unknowns: {mom.n_windows} windows for {p} unknowns "
                f"({lay.l_phi} critic + {lay.l_psi * lay.m} actor weights{' + 1 noise offset' if offset else ''})"
                f"{'; with instruments only windows that have a window before them count' if offset else ''}; "
                "record more data or use shorter windows/stride")
        j = int(np.argmin(mom.excitation_ratio))
        if mom.excitation_ratio[j] < MIN_EXCITATION:
            raise InsufficientExcitationError(
                f"no exploration in the data: input {j + 1} is a function of the state in the actor basis "
                f"(fraction of it not explained by the state {mom.excitation_ratio[j]:.1e} < {MIN_EXCITATION:.0e}), "
                "so the policy is not determined; add exploration noise to the behaviour input")
        G = lay.gram(mom.total)
        self.history_: list[dict[str, float]] = []
        best, since_best, reason = np.inf, 0, "max_iter"
        w_V = np.zeros(lay.l_phi)
        for it in range(1, int(self.max_iter) + 1):
            sol = solve(mom.R, lay.design_map(W, R, float(self.discount), offset), self.rank_rtol)
            self._check_policy(sol, G, lay, names, it)
            w_V, W_new = sol.theta[: lay.l_phi], sol.theta[lay.l_phi : lay.n_unknowns].reshape(lay.l_psi, lay.m)
            change = float(np.linalg.norm(W_new - W) / max(np.linalg.norm(W_new), 1e-300)) if W is not None else float("inf")
            W = W_new
            self.history_.append({"iteration": it, "weight_change": change, "residual": sol.residual,
                                  "rank": sol.rank, "condition": sol.condition})
            if self.on_iteration is not None:
                self.on_iteration(it, change, sol.residual)
            if change < self.tol:
                reason = "tol"
                break
            if np.isfinite(change):
                best, since_best = (change, 0) if change < best else (best, since_best + 1)
            if since_best >= int(self.patience):
                reason = "plateau"
                break
        self.critic_weights_, self.actor_weights_ = w_V, W
        self.n_iter_, self.stop_reason_ = len(self.history_), reason
        self.converged_ = reason == "tol" or (reason == "plateau" and best < np.sqrt(self.tol))
        self.n_features_in_ = trajs[0].n_states
        self.diagnostics_ = self._diagnostics(sol, mom, names, len(trajs))
        return self

    def _unknown_names(self, lay: MomentLayout) -> list[str]:
        critic = [f"V:{s}" for s in self.critic.names(self.var_names)]
        actor = [f"u{j + 1}:{s}" for s in self.actor.names(self.var_names) for j in range(lay.m)]
        return critic + actor

    def _check_policy(self, sol: Solution, G: FloatArray, lay: MomentLayout, names: list[str], it: int) -> None:
        effect = policy_effect(sol, G, lay.l_phi, lay.m)
        if effect > POLICY_EFFECT_LIMIT:
            p = sol.theta.shape[0]
            bad = [names[j] for j in undetermined_columns(sol) if j >= lay.l_phi]
            shown = ", ".join(bad[:8]) + (f", ... ({len(bad)} in all)" if len(bad) > 8 else "")
            raise InsufficientExcitationError(
                f"the policy is not determined by the data (iteration {it}): rank {sol.rank} of {p} unknowns, "
                f"column-scaled condition number {sol.condition_full:.2e} (limit {1 / self.rank_rtol:.0e}), "
                f"policy change along undetermined directions {effect:.2e}; undetermined actor terms: {shown}; "
                "add exploration or more varied data")

    def _diagnostics(self, sol: Solution, mom: Moments, names: list[str], n_traj: int) -> dict[str, Any]:
        lay = mom.layout
        return {
            "windows": mom.n_windows, "unknowns": int(sol.theta.shape[0]), "rank": sol.rank,
            "condition": sol.condition, "condition_full": sol.condition_full,
            "undetermined_terms": [names[j] for j in undetermined_columns(sol)],
            "excitation": [float(v) for v in mom.excitation_ratio], "samples": mom.n_samples, "trajectories": n_traj,
            "window_samples": mom.window_samples, "stride_samples": mom.stride_samples,
            "critic_terms": lay.l_phi, "actor_terms": lay.l_psi, "inputs": lay.m,
            "stop_reason": self.stop_reason_, "residual": self.history_[-1]["residual"],
            "estimator": mom.estimator, **self._instrument_diagnostics(sol, mom),
        }

    @staticmethod
    def _instrument_diagnostics(sol: Solution, mom: Moments) -> dict[str, Any]:
        if mom.instruments is None:
            return {}
        iv = mom.instruments
        return {"instruments": iv.n_instruments, "instrument_rank": iv.rank, "instrument_condition": iv.condition,
                "iv_lag_samples": mom.lag_samples, "noise_offset": float(sol.theta[-1]) if len(sol.theta) > mom.layout.n_unknowns else 0.0}

    # ---------------------------------------------------------------- prediction
    def _fitted(self) -> None:
        if not hasattr(self, "actor_weights_"):
            raise RuntimeError("this PolicyIterationTrainer is not fitted yet; call fit() first")

    def value(self, X: ArrayLike) -> FloatArray:
        """Learned value ``V(X)``: X (N, n) -> (N,)."""
        self._fitted()
        return np.atleast_2d(self.critic(np.atleast_2d(X))) @ self.critic_weights_

    def policy(self, X: ArrayLike) -> FloatArray:
        """Learned policy ``u(X)``: X (N, n) -> (N, m)."""
        self._fitted()
        return np.atleast_2d(self.actor(np.atleast_2d(X))) @ self.actor_weights_

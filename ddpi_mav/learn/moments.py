"""Trajectories and the window moments of the off-policy Bellman equation (ALGORITHM §2).

With ``u_i = W_i' psi`` every row of the policy-iteration least-squares problem is a fixed
linear combination of window moments that do not depend on the iteration (nor on lambda, Q)::

    dphi_k = phi(X(t_k+w)) - phi(X(t_k))                        (l_phi)
    mono_k = int mu(X)   for the distinct monomials mu among phi, psi_a psi_b and X'QX
    N_k    = int psi u'  (u held: kron(u_j, int psi) per interval, exact)

(and, for a callable initial policy ``u_0``, ``int psi u_0'`` and ``int u_0' R u_0``).
State integrals use the trapezoid rule on the logged time stamps, interval by interval; the
input is the zero-order hold ``u[k]`` on ``[t[k], t[k+1])``. The stacked moment matrix is
compressed once by a streaming (chunked) Householder QR: only its small triangular factor is
kept, so memory and the cost of each iteration do not grow with the log. With instrumental
variables (``estimator="iv"``) the kept factor is the moment matrix projected on the instruments
(:mod:`ddpi_mav.learn.estimators`), of the same small size.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import DataError
from ddpi_mav.learn.basis import PolynomialBasis
from ddpi_mav.learn.estimators import InstrumentedQR, InstrumentSummary, StreamingQR

FloatArray = NDArray[np.float64]
PolicyFn = Callable[[FloatArray], FloatArray]

#: windows / samples per chunk of the streaming QR (bounds the working memory; ~2k rows is fastest)
CHUNK_WINDOWS = 2048
CHUNK_SAMPLES = 16384


def _finite_check(name: str, a: FloatArray) -> None:
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        idx = tuple(int(i) for i in bad[0])
        raise DataError(f"{name}[{', '.join(map(str, idx))}] = {a[idx]!r} is not finite (sample index {idx[0]})")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Samples of one run: times ``t`` (N,) s, augmented states ``X`` (N, n), inputs ``u``.

    ``u`` is (N, m) or (N-1, m) (a 1-D array means m = 1); ``u[k]`` is the input held on
    ``[t[k], t[k+1])`` (zero-order hold, how set-points act), so a last row is ignored.
    Time must be strictly increasing; spacing may be non-uniform. Raises
    :class:`~ddpi_mav.errors.DataError` naming the offending index.

    ``instrument_X`` / ``instrument_u`` (optional, shapes of ``X`` / ``u``): an instrument trajectory
    for ``estimator="iv"``, e.g. noise-free proxies of the state and input built from exogenous
    signals only (exploration, reference). Each window's instruments are then its moments on the
    proxies over the same samples (no lag), instead of the moments of a lagged window.
    """

    t: FloatArray
    X: FloatArray
    u: FloatArray
    instrument_X: FloatArray | None = field(default=None, repr=False)
    instrument_u: FloatArray | None = field(default=None, repr=False)
    u_hold: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        X = np.array(self.X, dtype=float)
        u = np.array(self.u, dtype=float)
        if t.ndim != 1:
            raise DataError(f"t must be 1-D (N,), got shape {t.shape}")
        n = t.shape[0]
        if n < 2:
            raise DataError(f"a trajectory needs at least 2 samples, got {n}")
        X = X.reshape(-1, 1) if X.ndim == 1 else X
        u = u.reshape(-1, 1) if u.ndim == 1 else u
        if X.ndim != 2 or X.shape[0] != n:
            raise DataError(f"X must have shape ({n}, n) to match t, got {X.shape}")
        if u.ndim != 2 or u.shape[0] not in (n, n - 1):
            raise DataError(f"u must have shape ({n}, m) or ({n - 1}, m) to match t, got {u.shape}")
        if X.shape[1] < 1 or u.shape[1] < 1:
            raise DataError(f"X and u need at least one column, got {X.shape} and {u.shape}")
        for name, a in (("t", t), ("X", X), ("u", u[: n - 1])):
            _finite_check(name, a)
        dt = np.diff(t)
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataError(f"time not strictly increasing at index {k}: t[{k}] = {t[k]!r} <= t[{k - 1}] = {t[k - 1]!r}")
        for a in (t, X, u):
            a.setflags(write=False)
        self._set_instruments(X.shape, u.shape)
        hold = u[: n - 1]
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "u_hold", hold)

    def _set_instruments(self, x_shape: tuple[int, ...], u_shape: tuple[int, ...]) -> None:
        if (self.instrument_X is None) != (self.instrument_u is None):
            raise DataError("instrument_X and instrument_u must be given together")
        if self.instrument_X is None:
            return
        zx, zu = np.array(self.instrument_X, dtype=float), np.array(self.instrument_u, dtype=float)
        zx, zu = (zx.reshape(-1, 1) if zx.ndim == 1 else zx), (zu.reshape(-1, 1) if zu.ndim == 1 else zu)
        if zx.shape != x_shape or zu.shape != u_shape:
            raise DataError(f"instrument_X / instrument_u must have the shapes of X / u {x_shape} / {u_shape}, "
                            f"got {zx.shape} / {zu.shape}")
        _finite_check("instrument_X", zx)
        _finite_check("instrument_u", zu[: x_shape[0] - 1])
        object.__setattr__(self, "instrument_X", zx)
        object.__setattr__(self, "instrument_u", zu)

    def instrument_trajectory(self) -> Trajectory | None:
        """The instrument proxies as a trajectory on the same times (None when not given)."""
        if self.instrument_X is None:
            return None
        return Trajectory(self.t, self.instrument_X, self.instrument_u)

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_states(self) -> int:
        return int(self.X.shape[1])

    @property
    def n_inputs(self) -> int:
        return int(self.u.shape[1])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


def window_starts(n_samples: int, window: int, stride: int) -> NDArray[np.int64]:
    """Start indices of windows of ``window`` hold intervals every ``stride`` samples (none spans the end)."""
    last = n_samples - 1 - window
    return np.arange(0, last + 1, stride, dtype=np.int64) if last >= 0 else np.zeros(0, dtype=np.int64)


def samples_for(traj: Trajectory, seconds: float | None) -> int:
    """Hold intervals closest to ``seconds`` at the median spacing (ties up; at least 1; None -> 1)."""
    if seconds is None:
        return 1
    return max(1, int(np.floor(seconds / float(np.median(np.diff(traj.t))) + 0.5 + 1e-9)))


@dataclass(frozen=True, eq=False)
class MomentLayout:
    """Columns of the moment matrix and how each iteration's least-squares problem is built from them.

    Columns: ``dphi`` (critic differences over the window), ``mono`` (window integrals of the
    distinct monomials among ``phi``, ``psi_a psi_b`` and ``X'QX``), ``N`` (``int psi u'``, row-major
    (l_psi, m)) and, for a callable initial policy, ``N0`` (``int psi u_0'``) and ``r0`` (``int u_0'Ru_0``).
    """

    l_phi: int
    l_psi: int
    m: int
    with_u0: bool
    monomials: PolynomialBasis
    phi_index: NDArray[np.int64]  # (l_phi,) monomial column of each critic term
    pair_index: NDArray[np.int64]  # (l_psi, l_psi) monomial column of psi_a psi_b
    q_coef: FloatArray  # (n_mono,) X'QX = q_coef . monomials(X)

    @classmethod
    def build(cls, critic: PolynomialBasis, actor: PolynomialBasis, Q: FloatArray, m: int, with_u0: bool) -> MomentLayout:
        n = critic.n_vars
        pairs = (actor.exponents[:, None, :] + actor.exponents[None, :, :]).reshape(-1, n)
        eye = np.eye(n, dtype=np.int64)
        iq, jq = np.nonzero(np.triu(Q))
        quad = eye[iq] + eye[jq]
        index: dict[tuple[int, ...], int] = {}
        for row in np.vstack([critic.exponents, pairs, quad]):
            index.setdefault(tuple(int(v) for v in row), len(index))
        monomials = PolynomialBasis.from_exponents(np.array(list(index), dtype=np.int64))
        look = np.array([index[tuple(int(v) for v in r)] for r in np.vstack([critic.exponents, pairs, quad])])
        l_phi, l = critic.n_features, actor.n_features
        q_coef = np.zeros(monomials.n_features)
        np.add.at(q_coef, look[l_phi + l * l :], np.where(iq == jq, 1.0, 2.0) * Q[iq, jq])
        return cls(l_phi, l, m, with_u0, monomials, look[:l_phi], look[l_phi : l_phi + l * l].reshape(l, l), q_coef)

    @property
    def slices(self) -> dict[str, slice]:
        sizes = [("dphi", self.l_phi), ("mono", self.monomials.n_features), ("N", self.l_psi * self.m), ("dur", 1)]
        if self.with_u0:
            sizes += [("N0", self.l_psi * self.m), ("r0", 1)]
        out, start = {}, 0
        for name, size in sizes:
            out[name] = slice(start, start + size)
            start += size
        return out

    @property
    def n_moments(self) -> int:
        return list(self.slices.values())[-1].stop

    @property
    def n_unknowns(self) -> int:
        return self.l_phi + self.l_psi * self.m

    def gram(self, total: FloatArray) -> FloatArray:
        """``int psi psi'`` over the data from the summed moment rows."""
        return total[self.slices["mono"]][self.pair_index]

    def design_map(self, W: FloatArray | None, R: FloatArray, discount: float, offset: bool = False) -> FloatArray:
        """Map ``T`` with ``[Lambda | Upsilon] = M @ T`` for the iteration with actor weights ``W``.

        ``W=None`` is the callable initial policy (its ``N0``/``r0`` moments). Unknowns are
        ``[w_V, W_u.ravel()]`` with ``W_u`` (l_psi, m) row-major; the equation of window k is
        ``(dphi - lambda int phi) w_V - 2 sum int psi' W_u R (u_i - u) = -int (X'QX + u_i'R u_i)``.
        ``offset`` adds one unknown ``c`` (column: the window duration), the constant rate at which
        noise of covariance ``Sigma`` biases every window (``E[phi(x + n)] = phi(x) + Sigma`` for
        quadratic terms); ``T`` then has ``p + 2`` columns.
        """
        sl, l_phi, l, m = self.slices, self.l_phi, self.l_psi, self.m
        p = self.n_unknowns
        mono = sl["mono"].start
        T = np.zeros((self.n_moments, p + 1 + int(offset)))
        if offset:
            T[sl["dur"], p] = 1.0
            p += 1
        T[sl["dphi"], :l_phi] = np.eye(l_phi)
        T[mono + self.phi_index, np.arange(l_phi)] -= discount
        twoR = np.kron(np.eye(l), 2.0 * R)
        T[sl["N"], l_phi : l_phi + l * m] = twoR
        T[sl["mono"], p] = -self.q_coef
        if W is None:
            T[sl["N0"], l_phi : l_phi + l * m] = -twoR
            T[sl["r0"], p] = -1.0
            return T
        rows = np.broadcast_to((mono + self.pair_index)[:, :, None], (l, l, m))
        cols = np.broadcast_to(l_phi + np.arange(l)[:, None, None] * m + np.arange(m)[None, None, :], (l, l, m))
        np.add.at(T, (rows.ravel(), cols.ravel()), np.broadcast_to(-2.0 * (W @ R)[None], (l, l, m)).ravel())
        np.add.at(T[:, p], (mono + self.pair_index).ravel(), -(W @ R @ W.T).ravel())
        return T


@dataclass
class Moments:
    """Compressed moments of a dataset: the triangular factor of the stacked moment matrix and totals."""

    layout: MomentLayout
    R: FloatArray  # (n_moments, n_moments) upper triangular, M = Q R
    total: FloatArray  # (n_moments,) sum of all window rows (total integrals)
    n_windows: int
    n_samples: int
    window_samples: list[int]
    stride_samples: list[int]
    excitation_ratio: FloatArray  # (m,) per input ||u_j - best w' psi(X)|| / ||u_j|| over the samples
    estimator: str = "ols"
    instruments: InstrumentSummary | None = None  # "iv": instrument count, rank, scaled condition
    lag_samples: list[int] = field(default_factory=list)  # "iv": instrument window start, samples before


def _trapz_intervals(values: FloatArray, h: FloatArray) -> FloatArray:
    """Per-interval trapezoid integrals of sampled values (n_s, d) -> (n_s - 1, d)."""
    out = values[:-1] + values[1:]
    out *= (0.5 * h)[:, None]
    return out


def _window_sum(rows: FloatArray, starts: NDArray[np.int64], window: int) -> FloatArray:
    """Sums of ``window`` consecutive interval rows beginning at each start."""
    n = len(starts)
    if window == 1:
        return rows[starts]
    if n > 1 and starts[1] - starts[0] == window:  # contiguous, non-overlapping windows
        s0 = int(starts[0])
        blocks = rows[s0 : s0 + n * window].reshape(n, window, -1)
        out = blocks[:, 0] + blocks[:, 1]
        for j in range(2, window):
            out += blocks[:, j]
        return out
    out = rows[starts]
    for j in range(1, window):
        out += rows[starts + j]
    return out


def _chunk_rows(
    traj: Trajectory, a: int, b: int, starts: NDArray[np.int64], window: int, lay: MomentLayout,
    actor: PolynomialBasis, R: FloatArray, u0: PolicyFn | None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Moment rows (layout order) of the windows starting at ``starts`` (all inside samples a..b)."""
    X = traj.X[a : b + 1]
    u = traj.u_hold[a:b]
    h = np.diff(traj.t[a : b + 1])
    s0 = starts - a
    psi = actor(X)
    F = lay.monomials(X)
    held = (_trapz_intervals(psi, h)[:, :, None] * u[:, None, :]).reshape(len(h), -1)  # u held: exact
    sl = lay.slices
    rows = np.empty((len(starts), lay.n_moments))
    rows[:, sl["dphi"]] = F[s0 + window][:, lay.phi_index] - F[s0][:, lay.phi_index]
    rows[:, sl["mono"]] = _window_sum(_trapz_intervals(F, h), s0, window)
    rows[:, sl["N"]] = _window_sum(held, s0, window)
    rows[:, sl["dur"]] = _window_sum(h[:, None], s0, window)
    if u0 is not None:
        u0x = np.asarray(u0(X), dtype=float).reshape(len(X), lay.m)
        extra = np.hstack([(psi[:, :, None] * u0x[:, None, :]).reshape(len(X), -1), np.sum((u0x @ R) * u0x, axis=1)[:, None]])
        rows[:, sl["N0"].start :] = _window_sum(_trapz_intervals(extra, h), s0, window)
    return rows, psi[:-1], u


def compute_moments(
    trajectories: Sequence[Trajectory], critic: PolynomialBasis, actor: PolynomialBasis,
    Q: FloatArray, R: FloatArray, window_s: float | None = None, stride_s: float | None = None,
    initial_policy: PolicyFn | None = None, estimator: str = "ols", iv_lag_s: float | None = None,
) -> Moments:
    """Window moments of every trajectory, compressed by a streaming QR (windows never span two runs).

    ``estimator="iv"``: the instruments of a window are the moment row of the window of the same
    length that ends ``iv_lag_s`` (rounded to hold intervals, None = 1) before it starts, so they
    share no sample with it; windows without such a predecessor in their run are left out. A
    trajectory with instrument proxies (``Trajectory.instrument_X``) uses the same window on them instead.
    """
    m = trajectories[0].n_inputs
    lay = MomentLayout.build(critic, actor, Q, m, initial_policy is not None)
    iv = estimator == "iv"
    moment_qr = InstrumentedQR(lay.n_moments, lay.n_moments) if iv else StreamingQR(lay.n_moments)
    excite_qr = StreamingQR(actor.n_features + m)
    total = np.zeros(lay.n_moments)
    u_energy = 0.0
    n_windows = n_samples = 0
    wins, strides, lags = [], [], []
    for traj in trajectories:
        window = samples_for(traj, window_s)
        stride = samples_for(traj, stride_s) if stride_s is not None else window
        ztraj = traj.instrument_trajectory() if iv else None
        lag = window + samples_for(traj, iv_lag_s) if iv and ztraj is None else 0
        wins.append(window)
        strides.append(stride)
        lags.append(lag)
        starts = window_starts(traj.n_samples, window, stride)
        starts = starts[starts >= lag]
        n_samples += traj.n_samples
        per_chunk = max(1, min(CHUNK_WINDOWS, CHUNK_SAMPLES // stride))
        for c0 in range(0, len(starts), per_chunk):
            chunk = starts[c0 : c0 + per_chunk]
            a, b = int(chunk[0]), int(chunk[-1]) + window
            rows, psi, u = _chunk_rows(traj, a, b, chunk, window, lay, actor, R, initial_policy)
            if iv:
                zsrc = traj if ztraj is None else ztraj
                moment_qr.add(_chunk_rows(zsrc, a - lag, b - lag, chunk - lag, window, lay, actor, R, initial_policy)[0], rows)
            else:
                moment_qr.add(rows)
            total += rows.sum(axis=0)
            n_windows += rows.shape[0]
            keep = slice(0, min(len(u), stride * len(chunk)))
            excite_qr.add(np.hstack([psi[keep], u[keep]]))
            u_energy = u_energy + np.sum(u[keep] ** 2, axis=0)
    l = actor.n_features
    resid = np.linalg.norm(excite_qr.factor()[l:, l:], axis=0)  # per input: part not a function W' psi(X)
    ratio = np.where(u_energy > 0, resid / np.sqrt(np.maximum(u_energy, 1e-300)), 0.0)
    factor, summary = moment_qr.factor() if iv else (moment_qr.factor(), None)
    return Moments(lay, factor, total, n_windows, n_samples, wins, strides, ratio, estimator, summary, lags)

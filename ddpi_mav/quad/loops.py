"""The two learned loops of the quadrotor cascade: states, units, realised inputs, settings (pure).

Position loop: ``x_p = [pn, vn, pe, ve, pd, vd]`` (NED, m and m/s), input ``u_p`` (NED
acceleration, m/s^2) with ``pdd = u_p``; the set-point follows from ``u_p`` with
:func:`ddpi_mav.quad.cascade.thrust_attitude_from_accel`. Attitude loop:
``x_a = [phi, phidot, theta, thetadot, psi, psidot]`` (ZYX Euler angles, rad, and their rates,
rad/s), input the three normalised torques of SET_ACTUATOR_CONTROL_TARGET. Each law acts on the
augmented state ``X = [x - x_d, x_d]`` (12 values).

The realised position input is what acted on the vehicle, not what was asked: the applied
thrust (piecewise constant from the time each set-point took effect) along the MEASURED
body z axis, ``u_p = g e3 - k thrust R e3``, averaged exactly over every telemetry interval
with the attitude interpolated between samples (ALGORITHM §6: an input one interval late, or
assumed constant while the attitude lags, breaks the data). ``k = g / hover_thrust`` is
estimated from the logged velocities (least squares on ``dv = (g e3 - k T R e3) dt``), so
``u_p`` has physical units without a model of the vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav import frames
from ddpi_mav.errors import ConfigError, DataError
from ddpi_mav.learn.basis import PolynomialBasis
from ddpi_mav.quad.cascade import GRAVITY_M_S2

FloatArray = NDArray[np.float64]
E3 = np.array([0.0, 0.0, 1.0])
LOOPS = ("position", "attitude")

POSITION_STATE_NAMES = ("pn", "vn", "pe", "ve", "pd", "vd")
POSITION_STATE_UNITS = ("m", "m/s") * 3
POSITION_INPUT_NAMES = ("u_n", "u_e", "u_d")
POSITION_INPUT_UNITS = ("m/s^2",) * 3
ATTITUDE_STATE_NAMES = ("phi", "phidot", "theta", "thetadot", "psi", "psidot")
ATTITUDE_STATE_UNITS = ("rad", "rad/s") * 3
ATTITUDE_INPUT_NAMES = ("torque_roll", "torque_pitch", "torque_yaw")
ATTITUDE_INPUT_UNITS = ("normalised -1..1",) * 3
#: augmented-state indices of the reference positions: the plant is translation invariant, so a
#: law must not depend on where the trajectory is (its reference velocity carries the feed-forward)
POSITION_TRANSLATION_VARS = (6, 8, 10)
#: the angles of the attitude state (wrapped to [-pi, pi) in the error)
ANGLE_INDICES = (0, 2, 4)


def augmented_names(names: tuple[str, ...]) -> tuple[str, ...]:
    """Names of ``X = [x - x_d, x_d]``: ``e_<name>`` then ``<name>_d``."""
    return tuple(f"e_{n}" for n in names) + tuple(f"{n}_d" for n in names)


LOOP_NAMES = {
    "position": (augmented_names(POSITION_STATE_NAMES), POSITION_STATE_UNITS * 2, POSITION_INPUT_NAMES, POSITION_INPUT_UNITS),
    "attitude": (augmented_names(ATTITUDE_STATE_NAMES), ATTITUDE_STATE_UNITS * 2, ATTITUDE_INPUT_NAMES, ATTITUDE_INPUT_UNITS),
}


def interleave(values: ArrayLike, rates: ArrayLike) -> FloatArray:
    """``[v0, r0, v1, r1, v2, r2]`` from (..., 3) values and rates; shape (..., 6)."""
    v, r = np.broadcast_arrays(np.asarray(values, float), np.asarray(rates, float))
    return np.stack([v, r], axis=-1).reshape(v.shape[:-1] + (6,))


def position_state(p_ned_m: ArrayLike, v_ned_m_s: ArrayLike) -> FloatArray:
    """Position-loop state ``[pn, vn, pe, ve, pd, vd]`` from NED position (m) and velocity (m/s)."""
    return interleave(p_ned_m, v_ned_m_s)


def attitude_state(euler_rad: ArrayLike, euler_rate_rad_s: ArrayLike) -> FloatArray:
    """Attitude-loop state ``[phi, phidot, theta, thetadot, psi, psidot]`` (rad, rad/s)."""
    return interleave(euler_rad, euler_rate_rad_s)


def attitude_state_from_body_rates(euler_rad: ArrayLike, omega_frd_rad_s: ArrayLike) -> FloatArray:
    """Attitude-loop state from Euler angles and body rates (ATTITUDE message fields)."""
    return attitude_state(euler_rad, frames.euler_rates_from_body_rates(euler_rad, omega_frd_rad_s))


def augmented(x: ArrayLike, x_d: ArrayLike, angles: tuple[int, ...] = ()) -> FloatArray:
    """``X = [x - x_d, x_d]`` (..., 2n); the error components in ``angles`` are wrapped to [-pi, pi)."""
    x, x_d = np.broadcast_arrays(np.asarray(x, float), np.asarray(x_d, float))
    e = x - x_d
    if angles:
        e[..., list(angles)] = frames.wrap_pi(e[..., list(angles)])
    return np.concatenate([e, x_d], axis=-1)


# -- realised inputs ------------------------------------------------------------------------------
def hold_means(t_s: ArrayLike, t_from_s: ArrayLike, values: ArrayLike) -> FloatArray:
    """Exact mean over each interval ``[t[i], t[i+1]]`` of a piecewise-constant signal; (N-1, d).

    ``values[j]`` holds from ``t_from_s[j]`` (increasing) until the next one; before the first
    change the first value is assumed (the caller trims such samples).
    """
    t, tf = np.asarray(t_s, float), np.asarray(t_from_s, float)
    v = np.asarray(values, float).reshape(len(tf), -1)
    cum = np.concatenate([np.zeros((1, v.shape[1])), np.cumsum(v[:-1] * np.diff(tf)[:, None], axis=0)])
    j = np.clip(np.searchsorted(tf, t, side="right") - 1, 0, len(tf) - 1)
    integral = cum[j] + v[j] * (t - tf[j])[:, None]
    return np.diff(integral, axis=0) / np.diff(t)[:, None]


def thrust_axis_means(t_s: ArrayLike, body_z_ned: ArrayLike, t_from_s: ArrayLike, thrust: ArrayLike) -> FloatArray:
    """Mean of ``thrust(t) * b3(t)`` over each telemetry interval; (N-1, 3).

    ``thrust`` is piecewise constant (applied from ``t_from_s``), the body z axis ``b3`` (N, 3)
    is linear between the telemetry samples; the integral is exact for that model.
    """
    t, b3 = np.asarray(t_s, float), np.asarray(body_z_ned, float)
    tf, thr = np.asarray(t_from_s, float), np.asarray(thrust, float)
    n = len(t) - 1
    # sub-interval break points: telemetry times plus every thrust change inside an interval
    inside = tf[(tf > t[0]) & (tf < t[-1])]
    pts = np.union1d(t, inside)
    k = np.clip(np.searchsorted(t, pts, side="right") - 1, 0, n - 1)  # interval of each point
    frac = (pts - t[k]) / (t[k + 1] - t[k])
    b3_pts = b3[k] + frac[:, None] * (b3[k + 1] - b3[k])
    b3_pts[-1] = b3[-1]
    j = np.clip(np.searchsorted(tf, pts[:-1], side="right") - 1, 0, len(tf) - 1)
    pieces = (0.5 * (b3_pts[:-1] + b3_pts[1:])) * (thr[j] * np.diff(pts))[:, None]
    owner = np.clip(np.searchsorted(t, pts[:-1], side="right") - 1, 0, n - 1)
    out = np.zeros((n, 3))
    np.add.at(out, owner, pieces)
    return out / np.diff(t)[:, None]


def realised_accel(thrust_axis_mean: ArrayLike, accel_per_thrust_m_s2: float, gravity_m_s2: float = GRAVITY_M_S2) -> FloatArray:
    """Realised ``u_p = g e3 - k <thrust b3>`` (NED, m/s^2) from :func:`thrust_axis_means`."""
    return gravity_m_s2 * E3 - accel_per_thrust_m_s2 * np.asarray(thrust_axis_mean, float)


@dataclass(frozen=True)
class ThrustGain:
    """Thrust-to-acceleration gain estimated from data, with drag and constant offsets.

    Fitted model (NED, per window): ``dv/dt = g e3 - k thrust R e3 - D v + c`` with
    ``D = d I`` (linear drag, 1/s; one coefficient: a climb at a constant rate makes a separate
    vertical drag collinear with ``k``) and ``c = [c_n, c_e, 0]`` a constant horizontal
    acceleration (m/s^2: estimate biases, wind). A constant vertical offset cannot be told apart from
    ``k`` at a near-constant thrust: it is the hover-thrust estimate itself (``g - k thrust_hover = 0``). ``accel_per_thrust_m_s2`` is ``k`` (m/s^2 per unit
    normalised thrust), ``hover_thrust`` = g / k, ``residual_rms_m_s2`` the RMS of the unexplained
    acceleration over ``intervals`` windows.
    """

    accel_per_thrust_m_s2: float
    hover_thrust: float
    residual_rms_m_s2: float
    intervals: int
    drag_1_s: tuple[float, float] = (0.0, 0.0)  # (horizontal, vertical)
    offset_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def describe(self) -> dict[str, Any]:
        return {"accel_per_thrust_m_s2": self.accel_per_thrust_m_s2, "hover_thrust": self.hover_thrust,
                "residual_rms_m_s2": self.residual_rms_m_s2, "intervals": self.intervals,
                "drag_horizontal_1_s": self.drag_1_s[0], "drag_vertical_1_s": self.drag_1_s[1],
                "offset_ned_m_s2": list(self.offset_m_s2)}


#: the thrust-gain fit integrates over windows of about this length (s): the velocity noise at the
#: window ends then enters the regressors (window means) only through a few samples out of many
GAIN_WINDOW_S = 0.5


def _gain_rows(t: FloatArray, v: FloatArray, tb: FloatArray, window_s: float, g: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Design rows (3 per window) for ``[k, d, c_n, c_e]``, right-hand sides and window lengths."""
    h = np.diff(t)
    s_tb = np.concatenate([np.zeros((1, 3)), np.cumsum(tb * h[:, None], axis=0)])
    s_v = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v[1:] + v[:-1]) * h[:, None], axis=0)])
    edges = np.unique(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-12, window_s)))
    edges = edges[edges < len(t)]
    if edges[-1] != len(t) - 1:
        edges = np.append(edges, len(t) - 1)
    i0, i1 = edges[:-1], edges[1:]
    dt = t[i1] - t[i0]
    itb, iv = s_tb[i1] - s_tb[i0], s_v[i1] - s_v[i0]
    rhs = (v[i1] - v[i0]) - g * E3 * dt[:, None]
    A = np.zeros((len(dt), 3, 4))
    A[:, :, 0] = -itb
    A[:, :, 1] = -iv
    A[:, 0, 2], A[:, 1, 3] = dt, dt
    return A.reshape(-1, 4), rhs.reshape(-1), np.repeat(dt, 3)


def estimate_thrust_gain(
    pieces: list[tuple[FloatArray, FloatArray, FloatArray]], gravity_m_s2: float = GRAVITY_M_S2,
    window_s: float = GAIN_WINDOW_S,
) -> ThrustGain:
    """Least-squares ``k``, drag and offsets from ``(t (N,), v_ned (N, 3), thrust_axis_mean (N-1, 3))`` pieces.

    Over windows of ``window_s``: ``v(t1) - v(t0) - g e3 (t1 - t0) = -k int thrust b3 - D int v + c (t1 - t0)``,
    integrals exact for the held thrust and trapezoidal for v. Nothing assumes drag-free flight: on a
    vehicle with linear drag a fit without ``D`` underestimates ``k`` (PX4 SIH: 18.3 instead of 19.98).
    DataError when the thrust never acted or the gain is implausible.
    """
    rows, rhs, dts = [], [], []
    for t, v, tb in pieces:
        t, v, tb = np.asarray(t, float), np.asarray(v, float), np.asarray(tb, float)
        if len(t) < 3:
            continue
        A, b, dt = _gain_rows(t, v, tb, window_s, gravity_m_s2)
        rows.append(A), rhs.append(b), dts.append(dt)
    if not rows or not np.any(np.concatenate(rows)[:, 0]):
        raise DataError("no thrust acted in the data: cannot estimate the hover thrust")
    A, b, dt = np.concatenate(rows), np.concatenate(rhs), np.concatenate(dts)
    if A.shape[0] < 3 * 4:
        raise DataError(f"too little data to estimate the thrust gain ({A.shape[0] // 3} windows of {window_s:g} s)")
    theta = np.linalg.lstsq(A / dt[:, None], b / dt, rcond=None)[0]
    k = float(theta[0])
    if not k > gravity_m_s2:
        raise DataError(f"implausible thrust gain {k:.3g} m/s^2 per unit thrust (hover thrust would be >= 1)")
    resid = (A @ theta - b) / dt
    return ThrustGain(k, gravity_m_s2 / k, float(np.sqrt(3 * np.mean(resid**2))), int(len(resid) // 3),
                      (float(theta[1]), float(theta[1])), (float(theta[2]), float(theta[3]), 0.0))


# -- training settings ----------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopSettings:
    """Cost and approximators of one loop: ``Q_e`` (6, 6), ``R`` (3, 3), ``discount`` (lambda, 1/s)."""

    Q_e: tuple[float, ...]  # diagonal, 6 values in the loop-state order
    R: tuple[float, ...]  # diagonal, 3 values
    discount: float
    critic_degrees: tuple[int, ...] = (2,)
    actor_degrees: tuple[int, ...] = (1,)
    window_s: float = 0.01
    tol: float = 1e-5
    max_iter: int = 30
    per_axis: bool = False  # attitude: learn roll, pitch, yaw separately (see DEFAULTS)
    keep_unconverged: bool = False  # keep a law whose policy iteration did not converge
    smooth_hz: float = 0.0  # zero-phase low-pass of the measured states before training (Hz; 0 = off)
    q_inner: tuple[float, float] = (0.01, 1e-4)  # autopilot path: weight on the inner states (a, adot) per axis
    offsets: bool = True  # autopilot path: a constant in the bases (learns constant input offsets)
    position_input: str = "auto"  # autopilot logs: "auto" (by the inner-loop mismatch), "commanded" or "realised"
    kinematic_hz: float = 0.5  # autopilot path: velocity made consistent with the position below this (Hz; 0 = off)
    estimator: str = "auto"  # "ols", "iv" (instrumental variables) or "auto" (commanded formulation: iv, else ols)
    stride_s: float | None = None  # spacing of window starts (None: the window length, no overlap)
    iv_lag_s: float | None = None  # "iv": gap before the instrument window (None: one interval)
    instruments: str = "exogenous"  # "iv": proxies from the logged exploration (if any) or "lagged" windows
    commanded_window_s: float = 0.2  # "auto" on the commanded formulation: window length (s)
    commanded_stride_s: float = 0.016  # "auto" on the commanded formulation: spacing of window starts (s)
    shift_dead_time: bool = False  # commanded formulation: shift the input by the dead time (law optimal without it)
    consistent_data: str = "auto"  # commanded formulation: "on", "off", "auto" (on when the exploration < the estimates' inconsistency)
    observer_rad_s: float = 0.2  # consistent data: errors integrated from the realised acceleration, estimates below this (rad/s)
    highpass_rad_s: float = 1.0  # consistent data: zero-phase high-pass of the horizontal states and inputs (rad/s; 0 = off)
    pool_horizontal: str = "auto"  # commanded formulation: one north/east law from both axes' data ("auto": when alike; "off")

    def resolved(self, commanded: bool) -> LoopSettings:
        """Settings with ``estimator="auto"`` resolved: exogenous-instrument IV on ``commanded_window_s``
        windows every ``commanded_stride_s`` on the commanded formulation, least squares elsewhere."""
        if self.estimator != "auto":
            return self
        if not commanded:
            return replace(self, estimator="ols")
        return replace(self, estimator="iv", window_s=self.commanded_window_s, stride_s=self.commanded_stride_s)

    def Q_matrix(self) -> FloatArray:
        return np.diag(np.asarray(self.Q_e, float))

    def R_matrix(self) -> FloatArray:
        return np.diag(np.asarray(self.R, float))

    def describe(self) -> dict[str, Any]:
        return {"Q_e_diag": list(self.Q_e), "R_diag": list(self.R), "lambda": self.discount,
                "critic_degrees": list(self.critic_degrees), "actor_degrees": list(self.actor_degrees),
                "window_s": self.window_s, "tol": self.tol, "max_iter": self.max_iter, "per_axis": self.per_axis,
                "smooth_hz": self.smooth_hz, "q_inner": list(self.q_inner), "offsets": self.offsets,
                "position_input": self.position_input, "kinematic_hz": self.kinematic_hz, "estimator": self.estimator, "stride_s": self.stride_s, "iv_lag_s": self.iv_lag_s,
                "instruments": self.instruments, "shift_dead_time": self.shift_dead_time,
                "consistent_data": self.consistent_data, "observer_rad_s": self.observer_rad_s, "highpass_rad_s": self.highpass_rad_s,
                "pool_horizontal": self.pool_horizontal}


#: the seed's settings (Q_e = 100 I6, R = I3, lambda = 0.01, quadratic critic, linear actor, 10 ms windows)
SEED = {loop: LoopSettings((100.0,) * 6, (1.0,) * 3, 0.01) for loop in LOOPS}

#: defaults (``ddpi-mav train --help`` says why). Position: the seed's (u_p in m/s^2 keeps R = I
#: meaningful: poles -1.0 and -9.9 rad/s). Attitude: separate angle / rate weights (the seed's
#: Q_e = 100 I gives poles near -1 and -980 rad/s on the stub), roll/pitch poles near -40 rad/s,
#: learned per axis.
DEFAULTS = {
    "position": LoopSettings((100.0, 100.0) * 3, (1.0,) * 3, 0.01),
    "attitude": LoopSettings((300.0, 0.3) * 3, (1.0,) * 3, 0.01, per_axis=True),
}


def diagonal(text_or_values: Any, n: int, name: str) -> tuple[float, ...]:
    """A diagonal from one value (times identity), a per-axis (value, rate) pair (n = 6), or n values."""
    if isinstance(text_or_values, str):
        parts = [p for p in text_or_values.replace(" ", "").split(",") if p]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ConfigError(f"{name}: not a number list: {text_or_values!r}") from None
    else:
        values = [float(v) for v in np.atleast_1d(text_or_values)]
    if len(values) == 1:
        values = values * n
    elif len(values) == 2 and n == 6:
        values = values * 3
    if len(values) != n or not all(np.isfinite(v) and v > 0 for v in values):
        raise ConfigError(f"{name} needs 1, {'2 (value, rate) or ' if n == 6 else ''}{n} positive numbers, got {text_or_values!r}")
    return tuple(values)


def settings_with(base: LoopSettings, **changes: Any) -> LoopSettings:
    """``base`` with the given (non-None) fields replaced."""
    return replace(base, **{k: v for k, v in changes.items() if v is not None})


# -- what a loop's approximators contain ------------------------------------------------------------
#: an input whose unexplained fraction after the best linear fit on the state is below this is not
#: explored: with an attitude lag the realised input is never exactly a function of the state, so
#: the core's 1e-6 test passes on data without exploration (measured: 1e-4..6e-3 without, 0.2..0.9 with)
MIN_EXCITATION = 1e-2
#: a loop needs at least this much tracking data (s of vehicle time, all logs together)
MIN_TRAIN_S = 5.0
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


def behaviour_gains(loop: str, behaviour: dict) -> tuple[FloatArray, FloatArray] | None:
    """(kp, kd) per axis of the logged PD behaviour policy of ``loop`` (None when the log does not say)."""
    pol = behaviour.get("policy", {}) if isinstance(behaviour, dict) else {}
    part = pol.get(loop) if isinstance(pol, dict) else None
    try:
        if loop == "position":
            return np.full(3, float(part["kp_1_s2"])), np.full(3, float(part["kd_1_s"]))
        return np.asarray(part["kp"], float).reshape(3), np.asarray(part["kd"], float).reshape(3)
    except (KeyError, TypeError, ValueError):
        return None

"""The position loop through the autopilot's attitude loop: commanded input, inner-loop state (pure).

On the ``--inner autopilot`` path the attitude set-point is not realised at once (PX4: ~11 rad/s,
zeta ~0.6, ~50 ms dead time). The position loop then learns from the COMMANDED acceleration
``u_c = g e3 - k thrust_sp R(q_sp) e3`` (what the set-point asks for) with a state that carries the
inner loop's memory, per horizontal axis the realised acceleration ``a = g e3 - k thrust R e3``
(measured attitude, applied thrust) and its rate ``adot = -k thrust R (omega x e3)`` (measured body
rates). The data then obey an affine system (docs/autopilot_loop.md)::

    e_p' = e_v,   e_v' = a - d v + c - a_d,   [a, adot]' = f(a, adot, u_c)   (roughly linear)

The vertical axis has no attitude in its path (thrust acts through the motors only): it keeps the
realised input ``u_z = g - k <thrust b3_z>``. Constant offsets are carried by a constant in the bases.

The augmented state ``X`` (18) is, in this order: the errors ``[e_pn, e_vn, e_pe, e_ve, e_pd, e_vd]``,
the inner states ``[a_n, adot_n, a_e, adot_e, a_d, adot_d]`` (the vertical pair unused, zero) and the
reference ``[vn_d, an_d, ve_d, ae_d, vd_d, ad_d]`` (velocity and acceleration: translation
invariant, and closed on a circle, ``a_d' = -w^2 v_d``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav import frames
from ddpi_mav.errors import DataError
from ddpi_mav.quad.cascade import GRAVITY_M_S2

FloatArray = NDArray[np.float64]
E3 = np.array([0.0, 0.0, 1.0])
FORMULATION = "commanded"
REALISED = "realised"
ERROR_NAMES = ("e_pn", "e_vn", "e_pe", "e_ve", "e_pd", "e_vd")
INNER_NAMES = ("a_n", "adot_n", "a_e", "adot_e", "a_d", "adot_d")
REF_NAMES = ("vn_d", "an_d", "ve_d", "ae_d", "vd_d", "ad_d")
STATE_NAMES = ERROR_NAMES + INNER_NAMES + REF_NAMES
STATE_UNITS = ("m", "m/s") * 3 + ("m/s^2", "m/s^3") * 3 + ("m/s", "m/s^2") * 3
WIDTH = len(STATE_NAMES)
HORIZONTAL = (0, 1)
VERTICAL = 2


def axis_variables(axis: int) -> tuple[int, ...]:
    """Indices of ``X`` one axis's law uses: error, inner (horizontal only) and reference variables."""
    err, ref = (2 * axis, 2 * axis + 1), (12 + 2 * axis, 13 + 2 * axis)
    return err + ((6 + 2 * axis, 7 + 2 * axis) if axis in HORIZONTAL else ()) + ref


def inner_state(thrust: ArrayLike, euler_rad: ArrayLike, omega_frd_rad_s: ArrayLike, accel_per_thrust_m_s2: float,
                gravity_m_s2: float = GRAVITY_M_S2) -> FloatArray:
    """``[a_n, adot_n, a_e, adot_e, 0, 0]`` (..., 6) from the applied thrust, measured attitude and body rates.

    ``a = g e3 - k thrust R e3`` (NED, m/s^2), ``adot = -k thrust R (omega x e3)`` (m/s^3, the thrust held).
    """
    thrust = np.asarray(thrust, float)
    euler = np.asarray(euler_rad, float)
    w = np.asarray(omega_frd_rad_s, float)
    R = frames.rotation_from_euler(euler[..., 0], euler[..., 1], euler[..., 2])
    kt = accel_per_thrust_m_s2 * thrust[..., None]
    a = gravity_m_s2 * E3 - kt * R[..., :, 2]
    w_x_e3 = np.stack([w[..., 1], -w[..., 0], np.zeros_like(w[..., 0])], axis=-1)
    adot = -kt * np.einsum("...ij,...j->...i", R, w_x_e3)
    out = np.zeros(thrust.shape + (6,))
    out[..., 0], out[..., 1], out[..., 2], out[..., 3] = a[..., 0], adot[..., 0], a[..., 1], adot[..., 1]
    return out


def augmented(x_p: ArrayLike, x_pd: ArrayLike, a_d_ned_m_s2: ArrayLike, inner: ArrayLike) -> FloatArray:
    """``X`` (..., 18) from the position state and reference ``[pn, vn, pe, ve, pd, vd]`` (..., 6), the
    reference acceleration (..., 3) and :func:`inner_state` (..., 6)."""
    x_p, x_pd = np.asarray(x_p, float), np.asarray(x_pd, float)
    a_d = np.asarray(a_d_ned_m_s2, float)
    ref = np.stack([x_pd[..., 1], a_d[..., 0], x_pd[..., 3], a_d[..., 1], x_pd[..., 5], a_d[..., 2]], axis=-1)
    return np.concatenate([x_p - x_pd, np.asarray(inner, float), ref], axis=-1)


def commanded_accel(thrust_sp: ArrayLike, q_sp_wxyz: ArrayLike, accel_per_thrust_m_s2: float,
                    gravity_m_s2: float = GRAVITY_M_S2) -> FloatArray:
    """The commanded ``u_c = g e3 - k thrust_sp R(q_sp) e3`` (NED, m/s^2) of attitude set-points; (..., 3)."""
    b3 = frames.rotation_from_quat(np.asarray(q_sp_wxyz, float))[..., :, 2]
    return gravity_m_s2 * E3 - accel_per_thrust_m_s2 * np.asarray(thrust_sp, float)[..., None] * b3


#: candidate dead times of the attitude loop (s): 0 to 150 ms on PX4's 4 ms grid
DELAY_CANDIDATES_S = np.arange(0.0, 0.1501, 0.004)


def _rows(a: FloatArray, u: FloatArray, order: int, delay_steps: int) -> tuple[FloatArray, FloatArray]:
    """Regressors and targets of ``a[k] = sum_i c_i a[k-i] + sum_j b_j u[k-1-D-j] + c0`` (ARX(order, order))."""
    k = np.arange(max(order, delay_steps + order), len(a))
    cols = [a[k - i] for i in range(1, order + 1)] + [u[k - 1 - delay_steps - j] for j in range(order)]
    return np.stack(cols + [np.ones(len(k))], axis=-1), a[k]


def delay_fit_residual(t: FloatArray, a: FloatArray, u: FloatArray) -> float:
    """Relative residual of ``a[k+1] = c1 a[k] + c2 a[k-1] + c3 u[k] + c4 u[k-1] + c0`` (one axis, ARX(2, 2)).

    ``a`` (N,) the realised acceleration at the samples, ``u`` (N-1,) the commanded one held over each
    interval (shifted by a candidate dead time): the shift that explains ``a`` best is the dead time.
    """
    A, y = _rows(a, u, 2, 0)
    theta = np.linalg.lstsq(A, y, rcond=None)[0]
    return float(np.linalg.norm(A @ theta - y) / max(np.linalg.norm(y - y.mean()), 1e-300))


#: order of the inner-loop model the stability check identifies (ARX(n, n), docs/autopilot_loop.md section 9). On a 60 s
#: profile collect against the profile's linearised 10-state loop: ARX(2, 2) has 0.74 of gain at 15 rad/s where the
#: loop has 0.65, calls the model optimum unstable (radius 1.037 per 8 ms; truth 0.99207) and the stub-trained
#: double-integrator law stable (0.996; truth 1.0037). ARX(6, 6) per axis called the optimum unstable through a
#: 25-30 rad/s mode on 6 of 8 logs (1.001-1.015: estimate noise lifts its gain there, 0.64 at 20 rad/s against 0.33
#: noise-free); ARX(8, 8) pooled over both axes (:func:`fit_axis_models`, section 11) calls it stable on all 8
STABILITY_ORDER = 8


@dataclass(frozen=True)
class InnerModel:
    """``a[k] = sum_i c_i a[k-i] + sum_j b_j u[k-1-D-j] + c0`` (i = 1..n, j = 0..n-1): one horizontal axis's inner
    loop identified from the data (equation error, least squares), ``u[k]`` the commanded acceleration held over
    ``[t_k, t_{k+1})``, ``D`` whole samples of dead time; ``theta = [c_1..c_n, b_0..b_{n-1}, c0]``; ``residual`` the
    fit's relative residual."""

    order: int
    delay_steps: int
    theta: FloatArray
    residual: float

    def response(self, w_rad_s: ArrayLike, h_s: float) -> NDArray[np.complex128]:
        """Frequency response ``a / u`` at ``w_rad_s`` (rad/s) for the sample period ``h_s``."""
        n, th = self.order, self.theta
        z = np.exp(1j * np.asarray(w_rad_s, float) * h_s)
        num = sum(th[n + j] * z ** (-(1 + self.delay_steps + j)) for j in range(n))
        return num / (1.0 - sum(th[i - 1] * z ** (-i) for i in range(1, n + 1)))


def fit_inner_model(pairs: list[tuple[FloatArray, FloatArray]], order: int = STABILITY_ORDER,
                    max_delay_steps: int = 18) -> InnerModel:
    """The :class:`InnerModel` of ``order`` pooled over ``(a (N,), u (N-1,))`` pieces at the dead time (whole samples,
    0..``max_delay_steps``) with the smallest relative residual; DataError when no piece is long enough."""
    best = None
    for D in range(max_delay_steps + 1):
        rows = [_rows(a, u, order, D) for a, u in pairs if len(a) > D + 2 * order + 2]
        if not rows:
            raise DataError("no segment is long enough to identify the inner loop")
        A, y = np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows])
        theta = np.linalg.lstsq(A, y, rcond=None)[0]
        res = float(np.linalg.norm(A @ theta - y) / max(np.linalg.norm(y - y.mean()), 1e-300))
        if best is None or res < best.residual:
            best = InnerModel(order, D, theta, res)
    assert best is not None
    return best


#: the horizontal axes share one inner-loop model when their own ones differ by less than this (relative frequency
#: response at :data:`AGREEMENT_RAD_S`; measured on the profile's collects and the PX4 logs: at most 0.08)
POOL_TOLERANCE = 0.15
AGREEMENT_RAD_S = np.array([2.0, 4.0, 6.0, 8.0, 10.0])


def fit_axis_models(pairs_by_axis: list[list[tuple[FloatArray, FloatArray]]], h_s: float) -> list[InnerModel]:
    """One :class:`InnerModel` per axis (:func:`fit_inner_model` on its ``(a, u)`` pieces): a single model fitted to
    all axes' data when the axes' own models agree within :data:`POOL_TOLERANCE` at 2-10 rad/s (a quadrotor's roll
    and pitch loops; twice the data halves the estimate noise's share of the fit), else each axis's own."""
    own = [fit_inner_model(pairs) for pairs in pairs_by_axis]
    g = np.array([m.response(AGREEMENT_RAD_S, h_s) for m in own])
    spread = np.abs(g[:, None, :] - g[None, :, :])  # every pair of axes, every frequency
    if float(np.max(spread / np.maximum(np.abs(g).mean(axis=0), 1e-9))) >= POOL_TOLERANCE:
        return own
    shared = fit_inner_model([p for pairs in pairs_by_axis for p in pairs])
    return [shared] * len(own)


def closed_loop_radius(model: InnerModel, h_s: float, drag_1_s: float, gains: ArrayLike) -> float:
    """Spectral radius of one horizontal axis under ``u = -K [e_p, e_v, a, adot]`` on the identified plant.

    Plant (sample period ``h_s``): ``p+ = p + h v``, ``v+ = (1 - d h) v + h a``, the :class:`InnerModel` driven by
    the commands issued ``D`` samples and more earlier; ``adot ~ (a_k - a_{k-1}) / h``. Below 1: stable through the
    inner loop and its dead time (the cost of the law is not involved). State: ``[p, v, a_k..a_{k-n+1},
    u_{k-1}..u_{k-D-n+1}]``.
    """
    kp, kv, ka, kd = (float(g) for g in gains)
    n, D, th = model.order, model.delay_steps, model.theta
    ia, iu, nu = 2, 2 + n, D + n - 1
    size = iu + nu
    command = np.zeros(size)
    command[[0, 1, ia, ia + 1]] = [-kp, -kv, -ka - kd / h_s, kd / h_s]
    M = np.zeros((size, size))
    M[0, :2] = [1.0, h_s]
    M[1, 1], M[1, ia] = 1.0 - drag_1_s * h_s, h_s
    M[ia, ia:ia + n] = th[:n]
    for j in range(n):  # b_j u_{k-D-j}
        lag = D + j
        if lag == 0:
            M[ia] += th[n + j] * command
        else:
            M[ia, iu + lag - 1] += th[n + j]
    for i in range(1, n):
        M[ia + i, ia + i - 1] = 1.0
    if nu:
        M[iu] = command
        for j in range(1, nu):
            M[iu + j, iu + j - 1] = 1.0
    return float(np.abs(np.linalg.eigvals(M)).max())


#: the commanded formulation is used when the inner loop lags more than this (s): the shift of the commanded
#: acceleration that the realised one matches best (measured: PX4 SIH 168 ms; the stub's default vehicle
#: 32 ms, where the commanded input is nearly a function of the state and the realised formulation is exact)
INNER_LAG_LIMIT_S = 0.08
LAG_CANDIDATES_S = np.arange(0.0, 0.3001, 0.008)


def inner_mismatch(segments: list[tuple[FloatArray, FloatArray]]) -> float:
    """RMS of (realised - commanded) horizontal acceleration relative to the commanded one's spread.

    ``segments``: per segment ``(X (N, 18), u (N-1, 3))``, augmented states and commanded inputs held over
    the intervals.
    """
    a = np.concatenate([0.5 * (X[1:, [6, 8]] + X[:-1, [6, 8]]) for X, _ in segments])
    c = np.concatenate([u[:, :2] for _, u in segments])
    return float(np.sqrt(np.mean((a - c) ** 2)) / max(float(np.sqrt(np.mean((c - c.mean(0)) ** 2))), 1e-300))

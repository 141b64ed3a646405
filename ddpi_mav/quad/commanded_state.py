"""The position loop through the autopilot's attitude loop: its 18-value state and commanded input (pure).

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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav import frames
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
AXES = ("north", "east", "down")  # the NED axes, in the order of the inputs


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

"""The two learned loops of the quadrotor cascade: states, units and augmented states (pure).

Position loop: ``x_p = [pn, vn, pe, ve, pd, vd]`` (NED, m and m/s), input ``u_p`` (NED
acceleration, m/s^2) with ``pdd = u_p``; the set-point follows from ``u_p`` with
:func:`ddpi_mav.quad.cascade.thrust_attitude_from_accel`. Attitude loop:
``x_a = [phi, phidot, theta, thetadot, psi, psidot]`` (ZYX Euler angles, rad, and their rates,
rad/s), input the three normalised torques of SET_ACTUATOR_CONTROL_TARGET. Each law acts on the
augmented state ``X = [x - x_d, x_d]`` (12 values).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav import frames

FloatArray = NDArray[np.float64]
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

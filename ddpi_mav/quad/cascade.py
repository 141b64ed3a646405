"""The position-loop input and the thrust/attitude set-point it maps to (NED form of seed eq 3.14).

The position loop's input ``u_p`` is an acceleration in NED, m/s^2: the vehicle obeys
``pdd = u_p`` when the autopilot realises the set-point exactly. With ``T`` the total thrust
(N), ``m`` the mass and ``R`` the body FRD -> NED rotation, ``m pdd = m g e3 - T R e3``, so

    u_p = g e3 - k * thrust * R e3,        k = T_max / m  (m/s^2 per unit normalised thrust)

The learner does not know ``k``; it works with ``hover_thrust = g / k`` estimated from data.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav import frames

GRAVITY_M_S2 = 9.80665
E3 = np.array([0.0, 0.0, 1.0])


def thrust_attitude_from_accel(
    u_p_ned_m_s2: ArrayLike, yaw_rad: ArrayLike, hover_thrust: float, gravity_m_s2: float = GRAVITY_M_S2
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Attitude quaternion [w, x, y, z] and normalised thrust that realise ``u_p``.

    ``u_p_ned_m_s2`` shape (..., 3); ``yaw_rad`` broadcastable to (...). Returns ``(q_wxyz (..., 4),
    thrust (...))``; thrust is NOT clamped here (the streamer saturates). The body z axis points
    along ``g e3 - u_p``; the ZYX yaw is kept exactly as asked (PX4 ``bodyzToAttitude``).
    """
    u = np.asarray(u_p_ned_m_s2, dtype=float)
    specific = gravity_m_s2 * E3 - u  # thrust direction (body z, down) times |T|/m
    norm = np.linalg.norm(specific, axis=-1)
    safe = np.where(norm > 1e-9, norm, 1.0)
    b3 = np.where((norm > 1e-9)[..., None], specific / safe[..., None], E3)
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), norm.shape)
    c2 = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=-1)
    b1 = np.cross(c2, b3)
    b1_norm = np.linalg.norm(b1, axis=-1, keepdims=True)
    b1 = np.where(b1_norm > 1e-9, b1 / np.where(b1_norm > 1e-9, b1_norm, 1.0), np.array([1.0, 0.0, 0.0]))
    b2 = np.cross(b3, b1)
    rot = np.stack([b1, b2, b3], axis=-1)  # columns are the body axes in NED
    q = quat_from_rotation(rot)
    thrust = hover_thrust * norm / gravity_m_s2
    return q, thrust


def accel_from_thrust_attitude(
    thrust: ArrayLike, q_wxyz: ArrayLike, hover_thrust: float, gravity_m_s2: float = GRAVITY_M_S2
) -> NDArray[np.float64]:
    """The realised ``u_p`` (NED, m/s^2) of a normalised thrust acting at attitude ``q``; shape (..., 3)."""
    body_z = frames.rotation_from_quat(q_wxyz)[..., :, 2]
    k = gravity_m_s2 / hover_thrust
    return gravity_m_s2 * E3 - k * np.asarray(thrust, dtype=float)[..., None] * body_z


def quat_from_rotation(rot: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion [w, x, y, z] (w >= 0) from rotation matrices (..., 3, 3); Shepperd's method."""
    m = np.asarray(rot, dtype=float)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack(
        [
            np.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - tr, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - tr, m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 + 2 * m[..., 2, 2] - tr], -1),
        ],
        axis=-2,
    )
    diag = np.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], axis=-1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)

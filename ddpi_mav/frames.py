"""Frames and attitude conversions: world NED, body FRD, quaternions scalar-first [w, x, y, z].

All functions are pure and vectorised: angles in radians, leading batch dimensions allowed.
A quaternion ``q`` rotates body FRD vectors into NED (``v_ned = R(q) @ v_frd``), which is what
MAVLink's ATTITUDE_QUATERNION and SET_ATTITUDE_TARGET carry. Euler angles are the ZYX
(yaw, pitch, roll) sequence, as in PX4's ``Eulerf`` and MAVLink's ATTITUDE message.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def quat_from_euler(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Quaternion [w, x, y, z] (body FRD -> NED) from ZYX Euler angles in radians; shape (..., 4)."""
    hr, hp, hy = (np.asarray(a, dtype=float) / 2.0 for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def euler_from_quat(q: ArrayLike) -> FloatArray:
    """ZYX Euler angles [roll, pitch, yaw] in radians from quaternions [w, x, y, z]; shape (..., 3)."""
    q = quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternion(s) of the same shape; raises ValueError on a zero-norm quaternion."""
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0.0) or not np.all(np.isfinite(norm)):
        raise ValueError("quaternion with zero or non-finite norm")
    return q / norm


def quat_multiply(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product ``a * b`` of quaternions [w, x, y, z]; shapes broadcast."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def rotation_from_quat(q: ArrayLike) -> FloatArray:
    """Rotation matrices (body FRD -> NED) from quaternions [w, x, y, z]; shape (..., 3, 3)."""
    q = quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def rotation_from_euler(roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike) -> FloatArray:
    """Rotation matrices (body FRD -> NED) from ZYX Euler angles; shape (..., 3, 3)."""
    return rotation_from_quat(quat_from_euler(roll, pitch, yaw))


def euler_rates_from_body_rates(euler: ArrayLike, omega_frd: ArrayLike) -> FloatArray:
    """Euler-angle rates [phidot, thetadot, psidot] (rad/s) from body rates [p, q, r] (rad/s, FRD).

    ``euler`` is [roll, pitch, yaw]; shapes (..., 3). Singular at pitch = +-90 deg.
    """
    euler, omega = np.asarray(euler, dtype=float), np.asarray(omega_frd, dtype=float)
    phi, theta = euler[..., 0], euler[..., 1]
    p, q, r = omega[..., 0], omega[..., 1], omega[..., 2]
    sphi, cphi, ttheta, ctheta = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    return np.stack(
        [
            p + (q * sphi + r * cphi) * ttheta,
            q * cphi - r * sphi,
            (q * sphi + r * cphi) / ctheta,
        ],
        axis=-1,
    )


def body_rates_from_euler_rates(euler: ArrayLike, euler_rates: ArrayLike) -> FloatArray:
    """Body rates [p, q, r] (rad/s, FRD) from Euler-angle rates; the inverse of the above."""
    euler, rates = np.asarray(euler, dtype=float), np.asarray(euler_rates, dtype=float)
    phi, theta = euler[..., 0], euler[..., 1]
    dphi, dtheta, dpsi = rates[..., 0], rates[..., 1], rates[..., 2]
    sphi, cphi, stheta, ctheta = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    return np.stack(
        [
            dphi - dpsi * stheta,
            dtheta * cphi + dpsi * sphi * ctheta,
            -dtheta * sphi + dpsi * cphi * ctheta,
        ],
        axis=-1,
    )


def wrap_pi(angle: ArrayLike) -> FloatArray:
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi

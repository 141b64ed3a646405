"""Small quaternion helpers on plain floats (hot path: no numpy). Quaternions (w, x, y, z), body FRD -> NED."""

from __future__ import annotations

import math

Quat = tuple[float, float, float, float]


def mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product a (x) b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def conj(q: Quat) -> Quat:
    """Inverse of a unit quaternion."""
    return (q[0], -q[1], -q[2], -q[3])


def normalize(q: Quat) -> Quat:
    """Unit quaternion with w >= 0; identity for a zero or non-finite input."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not (n > 1e-12 and math.isfinite(n)):
        return (1.0, 0.0, 0.0, 0.0)
    s = 1.0 / n if q[0] >= 0 else -1.0 / n
    return (q[0] * s, q[1] * s, q[2] * s, q[3] * s)


def from_euler(roll: float, pitch: float, yaw: float) -> Quat:
    """ZYX Euler angles (rad) -> quaternion."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def to_euler(q: Quat) -> tuple[float, float, float]:
    """Quaternion -> ZYX Euler (roll, pitch, yaw) in rad (PX4 ``Eulerf(q)``)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1 else -1.0 if s < -1 else s)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_of(q: Quat) -> float:
    """ZYX yaw (rad)."""
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def body_z(q: Quat) -> tuple[float, float, float]:
    """Third column of R(q): the body z (down) axis expressed in NED."""
    w, x, y, z = q
    return (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))


def rotate_to_body(q: Quat, v: tuple[float, float, float]) -> tuple[float, float, float]:
    """R(q)^T v: an NED vector in body FRD axes."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y + w * z) * v[1] + 2 * (x * z - w * y) * v[2],
            2 * (x * y - w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z + w * x) * v[2],
            2 * (x * z + w * y) * v[0] + 2 * (y * z - w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2])


def from_body_z(b3: tuple[float, float, float], yaw: float) -> Quat:
    """Attitude whose body z axis is the unit vector ``b3`` (NED) with ZYX yaw ``yaw`` (PX4 bodyzToAttitude)."""
    c2 = (-math.sin(yaw), math.cos(yaw), 0.0)
    b1 = (c2[1] * b3[2] - c2[2] * b3[1], c2[2] * b3[0] - c2[0] * b3[2], c2[0] * b3[1] - c2[1] * b3[0])
    n = math.sqrt(b1[0] ** 2 + b1[1] ** 2 + b1[2] ** 2)
    if n < 1e-9:
        return from_euler(0.0, 0.0, yaw)
    b1 = (b1[0] / n, b1[1] / n, b1[2] / n)
    b2 = (b3[1] * b1[2] - b3[2] * b1[1], b3[2] * b1[0] - b3[0] * b1[2], b3[0] * b1[1] - b3[1] * b1[0])
    return from_matrix_columns(b1, b2, b3)


def from_matrix_columns(c1: tuple[float, float, float], c2: tuple[float, float, float],
                        c3: tuple[float, float, float]) -> Quat:
    """Quaternion of the rotation matrix with columns c1, c2, c3 (Shepperd's method)."""
    m00, m10, m20 = c1
    m01, m11, m21 = c2
    m02, m12, m22 = c3
    tr = m00 + m11 + m22
    if tr > 0:
        s = 2 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    return normalize(q)

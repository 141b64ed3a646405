"""Reference trajectories for the position loop: spiral, circle, figure-eight, hover, line.

Everything is NED (north, east, down), metres and seconds, and vectorised: ``t`` of any shape
gives arrays of shape ``t.shape + (3,)``. Each reference is ``origin_ned_m + shape(t)``; the
seed's spiral ``[2 sin 0.5t, 2 cos 0.5t, 0.8t]`` (z up) is ``north = r sin wt, east = r cos wt,
down = -climb t`` here, so it starts at ``origin + [0, r, 0]`` and climbs.

:class:`Transition` is a quintic (minimum-jerk) segment that joins a hover point to any
reference's initial position, velocity and acceleration (used for the climb to the start).
The reference state of the augmented position loop is :meth:`ReferencePoint.x_d`:
``[pn, vn, pe, ve, pd, vd]`` (the ordering of ``ddpi_mav.quad.loops.position_state``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.errors import ConfigError

FloatArray = NDArray[np.float64]
_ZERO3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ReferencePoint:
    """Reference position/velocity/acceleration/jerk (NED) and yaw at times ``t_s``.

    Shapes: ``t_s`` (...), vectors (..., 3), ``yaw_rad`` (...).
    """

    t_s: FloatArray
    p_ned_m: FloatArray
    v_ned_m_s: FloatArray
    a_ned_m_s2: FloatArray
    j_ned_m_s3: FloatArray
    yaw_rad: FloatArray

    def x_d(self) -> FloatArray:
        """Reference state ``[pn, vn, pe, ve, pd, vd]``, shape (..., 6)."""
        p, v = self.p_ned_m, self.v_ned_m_s
        return np.stack([p[..., 0], v[..., 0], p[..., 1], v[..., 1], p[..., 2], v[..., 2]], axis=-1)


@dataclass(frozen=True)
class Reference:
    """Base class: ``origin_ned_m`` plus a shape defined by :meth:`_shape` (relative, NED)."""

    origin_ned_m: tuple[float, float, float] = _ZERO3
    yaw_rad: float = 0.0
    name = "reference"

    def __call__(self, t_s: ArrayLike) -> ReferencePoint:
        """The reference at times ``t_s`` (s, since the start of the reference)."""
        t = np.asarray(t_s, dtype=float)
        p, v, a, j = self._shape(t)
        p = p + np.asarray(self.origin_ned_m, dtype=float)
        return ReferencePoint(t, p, v, a, j, np.full(t.shape, float(self.yaw_rad)))

    def _shape(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        raise NotImplementedError

    def anchored_at(self, start_ned_m: ArrayLike) -> "Reference":
        """A copy whose position at ``t = 0`` is ``start_ned_m`` (same shape, shifted origin)."""
        p0 = self._shape(np.zeros(()))[0]
        origin = np.asarray(start_ned_m, dtype=float) - p0
        return replace(self, origin_ned_m=tuple(float(x) for x in origin))

    def params(self) -> dict:
        """JSON-ready description (name and every parameter) for the flight log metadata."""
        return {"name": self.name, **{k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}}


def _stack(n: FloatArray, e: FloatArray, d: FloatArray) -> FloatArray:
    n, e, d = np.broadcast_arrays(n, e, d)
    return np.stack([n, e, d], axis=-1).astype(float)


@dataclass(frozen=True)
class Spiral(Reference):
    """``n = r sin(w t)``, ``e = r cos(w t)``, ``d = -climb t`` (the seed's spiral in NED)."""

    radius_m: float = 2.0
    rate_rad_s: float = 0.5
    climb_m_s: float = 0.8
    name = "spiral"

    def _shape(self, t):
        r, w, c = self.radius_m, self.rate_rad_s, self.climb_m_s
        s, co, z = np.sin(w * t), np.cos(w * t), np.zeros_like(t)
        p = _stack(r * s, r * co, -c * t)
        v = _stack(r * w * co, -r * w * s, np.full_like(t, -c))
        a = _stack(-r * w**2 * s, -r * w**2 * co, z)
        j = _stack(-r * w**3 * co, r * w**3 * s, z)
        return p, v, a, j


@dataclass(frozen=True)
class Circle(Spiral):
    """The spiral without climb: a horizontal circle of ``radius_m`` at ``rate_rad_s``."""

    climb_m_s: float = 0.0
    name = "circle"


@dataclass(frozen=True)
class FigureEight(Reference):
    """Lemniscate of Gerono: ``n = r sin(w t)``, ``e = (r/2) sin(2 w t)``, ``d = -climb t``."""

    radius_m: float = 2.0
    rate_rad_s: float = 0.5
    climb_m_s: float = 0.0
    name = "figure-eight"

    def _shape(self, t):
        r, w, c = self.radius_m, self.rate_rad_s, self.climb_m_s
        s1, c1, s2, c2, z = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t), np.zeros_like(t)
        p = _stack(r * s1, 0.5 * r * s2, -c * t)
        v = _stack(r * w * c1, r * w * c2, np.full_like(t, -c))
        a = _stack(-r * w**2 * s1, -2 * r * w**2 * s2, z)
        j = _stack(-r * w**3 * c1, -4 * r * w**3 * c2, z)
        return p, v, a, j


@dataclass(frozen=True)
class Hover(Reference):
    """Stay at ``origin_ned_m``."""

    name = "hover"

    def _shape(self, t):
        z = _stack(np.zeros_like(t), np.zeros_like(t), np.zeros_like(t))
        return z, z, z, z


@dataclass(frozen=True)
class Line(Reference):
    """Straight line at ``speed_m_s`` along ``heading_rad`` (from north, towards east), climbing at ``climb_m_s``."""

    speed_m_s: float = 0.5
    heading_rad: float = 0.0
    climb_m_s: float = 0.0
    name = "line"

    def _shape(self, t):
        vn, ve = self.speed_m_s * math.cos(self.heading_rad), self.speed_m_s * math.sin(self.heading_rad)
        z = np.zeros_like(t)
        p = _stack(vn * t, ve * t, -self.climb_m_s * t)
        v = _stack(np.full_like(t, vn), np.full_like(t, ve), np.full_like(t, -self.climb_m_s))
        zero = _stack(z, z, z)
        return p, v, zero, zero


@dataclass(frozen=True)
class Transition(Reference):
    """Quintic from rest at ``origin_ned_m`` to ``end_*`` over ``duration_s``; holds the end state after.

    Position, velocity and acceleration are continuous at both ends, so a flight can climb
    from a hover point into any reference without a step.
    """

    duration_s: float = 1.0
    end_p_ned_m: tuple[float, float, float] = _ZERO3
    end_v_ned_m_s: tuple[float, float, float] = _ZERO3
    end_a_ned_m_s2: tuple[float, float, float] = _ZERO3
    name = "transition"

    def _coefficients(self) -> FloatArray:
        """Quintic coefficients (6, 3) of the relative position in ``tau = t / T``."""
        big_t = self.duration_s
        p1 = np.asarray(self.end_p_ned_m, float) - np.asarray(self.origin_ned_m, float)
        v1, a1 = np.asarray(self.end_v_ned_m_s, float) * big_t, np.asarray(self.end_a_ned_m_s2, float) * big_t**2
        # p(0)=p'(0)=p''(0)=0; p(1)=p1, p'(1)=v1, p''(1)=a1 (derivatives in tau)
        c3 = 10 * p1 - 4 * v1 + 0.5 * a1
        c4 = -15 * p1 + 7 * v1 - a1
        c5 = 6 * p1 - 3 * v1 + 0.5 * a1
        zero = np.zeros(3)
        return np.stack([zero, zero, zero, c3, c4, c5])

    def _shape(self, t):
        big_t = self.duration_s
        c = self._coefficients()
        tau = np.clip(t / big_t, 0.0, 1.0)[..., None]
        p = c[3] * tau**3 + c[4] * tau**4 + c[5] * tau**5
        v = (3 * c[3] * tau**2 + 4 * c[4] * tau**3 + 5 * c[5] * tau**4) / big_t
        a = (6 * c[3] * tau + 12 * c[4] * tau**2 + 20 * c[5] * tau**3) / big_t**2
        j = (6 * c[3] + 24 * c[4] * tau + 60 * c[5] * tau**2) / big_t**3
        after = (t > big_t)[..., None]
        dt = np.maximum(t - big_t, 0.0)[..., None]
        v_end, a_end = np.asarray(self.end_v_ned_m_s, float), np.asarray(self.end_a_ned_m_s2, float)
        p = np.where(after, p + v_end * dt + 0.5 * a_end * dt**2, p)  # constant-acceleration extrapolation
        v = np.where(after, v_end + a_end * dt, v)
        a = np.where(after, a_end, a)
        j = np.where(after, 0.0, j)
        return p, v, a, j


def transition_to(
    start_ned_m: ArrayLike, target: Reference, speed_m_s: float = 1.0, min_duration_s: float = 2.0
) -> Transition:
    """A :class:`Transition` from rest at ``start_ned_m`` into ``target`` at its ``t = 0``.

    The duration is ``max(min_duration_s, 1.875 * distance / speed_m_s)`` (1.875 = the peak of a
    minimum-jerk velocity profile), so the peak speed stays near ``speed_m_s``.
    """
    end = target(0.0)
    distance = float(np.linalg.norm(end.p_ned_m - np.asarray(start_ned_m, float)))
    duration = max(float(min_duration_s), 1.875 * distance / max(float(speed_m_s), 1e-6))
    as3 = lambda x: tuple(float(v) for v in np.asarray(x).reshape(3))  # noqa: E731
    return Transition(
        origin_ned_m=as3(start_ned_m),
        yaw_rad=target.yaw_rad,
        duration_s=duration,
        end_p_ned_m=as3(end.p_ned_m),
        end_v_ned_m_s=as3(end.v_ned_m_s),
        end_a_ned_m_s2=as3(end.a_ned_m_s2),
    )


#: CLI name -> class
REFERENCES: dict[str, type[Reference]] = {
    "spiral": Spiral,
    "circle": Circle,
    "figure-eight": FigureEight,
    "hover": Hover,
    "line": Line,
}


@dataclass(frozen=True)
class ReferenceSpec:
    """CLI-level parameters; :func:`make_reference` keeps those the chosen shape has."""

    name: str = "spiral"
    radius_m: float = 2.0
    rate_rad_s: float = 0.5
    climb_m_s: float | None = None
    speed_m_s: float = 0.5
    heading_rad: float = 0.0
    yaw_rad: float = 0.0
    origin_ned_m: tuple[float, float, float] = field(default=_ZERO3)


def make_reference(spec: ReferenceSpec) -> Reference:
    """Build the named reference; ConfigError for an unknown name or a non-positive radius."""
    cls = REFERENCES.get(spec.name)
    if cls is None:
        raise ConfigError(f"unknown trajectory {spec.name!r}; choose one of {', '.join(REFERENCES)}")
    if spec.radius_m <= 0:
        raise ConfigError(f"radius must be positive, got {spec.radius_m} m")
    names = set(cls.__dataclass_fields__)
    values = {k: v for k, v in asdict(spec).items() if k in names and k != "name" and v is not None}
    values["origin_ned_m"] = tuple(float(x) for x in spec.origin_ned_m)
    return cls(**values)

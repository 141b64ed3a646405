"""Stability margins of a horizontal position law on the inner loop identified from the data (pure).

The loop is broken at the commanded acceleration ``u_c`` (m/s^2), the input the law sends and the
autopilot's attitude loop realises. On the identified plant (sample period ``h`` s; drag ``d`` 1/s; the
:class:`~ddpi_mav.training.autopilot_loop.inner_model.InnerModel` ARX with its dead time ``D`` samples)::

    x+ = A x + B u,   u = F x   (F: the law -K [e_p, e_v, a, adot], adot = (a_k - a_{k-1}) / h)

with ``x = [p, v, a_k..a_{k-n+1}, u_{k-1}..u_{k-D-n+1}]``. The loop transfer is ``L(z) = -F (zI - A)^-1 B``;
the closed loop ``A + B F`` is the one :func:`ddpi_mav.training.autopilot_loop.stability.closed_loop_radius` measures.

Margins (docs/autopilot_loop.md section 13):

- *gain margin*: the factor ``g`` on the inner loop's gain (``A + g B F``) that first makes the loop
  unstable, above 1 (``upper``) and below 1 (``lower``);
- *delay margin*: the extra dead time (s) between the law and the inner loop that first makes it
  unstable (the phase margin over the crossover frequency, the smallest over the crossovers);
- *damping*: the smallest damping ratio of the closed-loop poles (``s = ln z / h``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ddpi_mav.training.autopilot_loop.inner_model import InnerModel

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Requirement:
    """What an accepted law must keep on the identified inner loop: gain margins (factors), delay margin (s) and
    closed-loop damping (ratio). Measured on real PX4 SIH (docs/autopilot_loop.md section 13): the laws that flew well
    had x1.50-x4.76, 60-105 ms and 0.15-0.45; the law that oscillated x1.14, 9 ms, 0.05. 50 ms covers the companion's
    own sampling and link (set-points every 10 ms, state-to-applied latency up to ~30 ms) and a few samples of error
    in the identified dead time; the inner loop's gain may be 40 % higher or 30 % lower than identified."""

    gain_upper: float = 1.4
    gain_lower: float = 0.7
    delay_s: float = 0.05
    damping: float = 0.1


@dataclass(frozen=True)
class Margins:
    """The margins of one axis: ``gain_upper`` / ``gain_lower`` factors (inf / 0 when none), ``delay_s`` (s, inf when
    the loop never crosses unit gain), ``crossover_rad_s`` (rad/s, nan when none), ``damping`` and
    ``damping_rad_s`` (the least damped closed-loop pole and its natural frequency), ``radius`` per sample."""

    gain_upper: float
    gain_lower: float
    delay_s: float
    crossover_rad_s: float
    damping: float
    damping_rad_s: float
    radius: float

    def shortfall(self, need: Requirement) -> str | None:
        """The first requirement this law misses, as a phrase with the figures; None when all hold."""
        if not self.radius < 1.0:
            return f"unstable (spectral radius {self.radius:.5f} >= 1)"
        if self.gain_upper < need.gain_upper:
            return f"gain margin x{self.gain_upper:.2f} (needs x{need.gain_upper:g})"
        if self.gain_lower > need.gain_lower:
            return f"gain margin x{self.gain_lower:.2f} below (needs x{need.gain_lower:g})"
        if self.delay_s < need.delay_s:
            return (f"delay margin {self.delay_s * 1000:.0f} ms at {self.crossover_rad_s:.1f} rad/s crossover "
                    f"(needs {need.delay_s * 1000:.0f} ms)")
        if self.damping < need.damping:
            return f"damping {self.damping:.2f} at {self.damping_rad_s:.1f} rad/s (needs {need.damping:g})"
        return None

    def describe(self) -> dict[str, float]:
        return {"gain_upper": self.gain_upper, "gain_lower": self.gain_lower, "delay_s": self.delay_s,
                "crossover_rad_s": self.crossover_rad_s, "damping": self.damping,
                "damping_rad_s": self.damping_rad_s, "radius": self.radius}

    def summary(self) -> str:
        """One line of figures."""
        if not self.radius < 1.0:
            return f"unstable (spectral radius {self.radius:.5f} per sample)"
        return (f"gain x{self.gain_lower:.2f}..x{self.gain_upper:.2f}, delay {self.delay_s * 1000:.0f} ms "
                f"(crossover {self.crossover_rad_s:.1f} rad/s), damping {self.damping:.2f} "
                f"at {self.damping_rad_s:.1f} rad/s")


def open_loop(model: InnerModel, h_s: float, drag_1_s: float, gains: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(A, B, F)`` of one horizontal axis (module docstring): ``gains = [K_p, K_v, K_a, K_adot]``."""
    kp, kv, ka, kd = (float(g) for g in gains)
    n, D, th = model.order, model.delay_steps, model.theta
    ia, iu, nu = 2, 2 + n, D + n - 1  # where a_k and u_{k-1} sit, and how many past inputs the state holds
    size = iu + nu
    A, B, F = np.zeros((size, size)), np.zeros(size), np.zeros(size)
    A[0, :2] = [1.0, h_s]
    A[1, 1], A[1, ia] = 1.0 - drag_1_s * h_s, h_s
    A[ia, ia:ia + n] = th[:n]
    A[ia + 1:ia + n, ia:ia + n - 1] += np.eye(n - 1)
    for j in range(n):  # a_{k+1} += b_j u_{k-D-j}
        lag = D + j
        if lag == 0:
            B[ia] += th[n + j]
        else:
            A[ia, iu + lag - 1] += th[n + j]
    if nu:
        B[iu] = 1.0
        A[iu + 1:iu + nu, iu:iu + nu - 1] += np.eye(nu - 1)
    F[[0, 1, ia, ia + 1]] = [-kp, -kv, -ka - kd / h_s, kd / h_s]
    return A, B, F


def _radius(A: FloatArray, B: FloatArray, F: FloatArray, g: float = 1.0) -> float:
    return float(np.abs(np.linalg.eigvals(A + g * np.outer(B, F))).max())


def _edge(A, B, F, stable_g: float, unstable_g: float, steps: int = 40) -> float:
    """Bisection (geometric) between a stable and an unstable loop gain."""
    for _ in range(steps):
        mid = np.sqrt(stable_g * unstable_g)
        stable_g, unstable_g = (mid, unstable_g) if _radius(A, B, F, mid) < 1.0 else (stable_g, mid)
    return float(np.sqrt(stable_g * unstable_g))


def gain_margins(A: FloatArray, B: FloatArray, F: FloatArray, span: float = 20.0) -> tuple[float, float]:
    """``(upper, lower)``: the nearest factors above and below 1 on the input that make the loop unstable (inf / 0
    when none within ``span``x); assumes the loop is stable at 1."""
    grid = np.geomspace(1.0, span, 60)
    out = []
    for g in (grid, 1.0 / grid):
        bad = next((k for k in range(1, len(g)) if not _radius(A, B, F, g[k]) < 1.0), None)
        out.append(_edge(A, B, F, g[bad - 1], g[bad]) if bad is not None else (np.inf if g[-1] > 1 else 0.0))
    return out[0], out[1]


def loop_transfer(A: FloatArray, B: FloatArray, F: FloatArray, w_rad_s: ArrayLike, h_s: float) -> NDArray[np.complex128]:
    """``L = -F (zI - A)^-1 B`` at ``z = exp(j w h)`` (negative-feedback convention: the loop is ``1 + L``)."""
    z = np.exp(1j * np.asarray(w_rad_s, float) * h_s)
    eye = np.eye(len(B))
    return np.array([-F @ np.linalg.solve(zk * eye - A, B) for zk in z])


def delay_margin(A: FloatArray, B: FloatArray, F: FloatArray, h_s: float, points: int = 4000) -> tuple[float, float]:
    """``(delay_s, crossover_rad_s)``: the smallest phase margin over its crossover frequency among the crossovers of
    ``|L| = 1`` up to the Nyquist frequency (inf, nan when ``|L|`` never crosses 1)."""
    w = np.geomspace(0.05, np.pi / h_s * 0.999, points)
    L = loop_transfer(A, B, F, w, h_s)
    mag = np.abs(L)
    best = (np.inf, np.nan)
    for k in np.flatnonzero(np.diff(np.sign(mag - 1.0)) != 0):
        f = (1.0 - mag[k]) / (mag[k + 1] - mag[k])  # linear interpolation in the magnitude
        wc = w[k] + f * (w[k + 1] - w[k])
        Lc = loop_transfer(A, B, F, [wc], h_s)[0]
        pm = np.pi + np.angle(Lc)  # phase margin (rad), in (0, 2 pi)
        pm = pm % (2 * np.pi)
        if pm / wc < best[0]:
            best = (float(pm / wc), float(wc))
    return best


#: the band (rad/s) whose closed-loop poles the damping requirement looks at: the outer loop and the attitude loop
#: (PX4 SIH ~11 rad/s). Above it an ARX(8, 8) has poles of its own near the Nyquist frequency (damping 0.03-0.05 at
#: 220-390 rad/s on the PX4 logs) that no law moves and no flight shows.
DAMPING_BAND_RAD_S = 60.0


def least_damping(A: FloatArray, B: FloatArray, F: FloatArray, h_s: float,
                  band_rad_s: float = DAMPING_BAND_RAD_S) -> tuple[float, float]:
    """``(zeta, wn_rad_s)`` of the least damped closed-loop pole below ``band_rad_s`` (poles at the origin, pure
    delays, left out; ``(1, 0)`` when there is none)."""
    z = np.linalg.eigvals(A + np.outer(B, F))
    z = z[np.abs(z) > 1e-9]
    s = np.log(z.astype(complex)) / h_s
    s = s[np.abs(s) < band_rad_s]
    if not len(s):
        return 1.0, 0.0
    wn = np.abs(s)
    zeta = -s.real / np.maximum(wn, 1e-12)
    k = int(np.argmin(zeta))
    return float(zeta[k]), float(wn[k])


def axis_margins(model: InnerModel, h_s: float, drag_1_s: float, gains: ArrayLike) -> Margins:
    """Every margin of the law ``gains = [K_p, K_v, K_a, K_adot]`` on one axis's identified inner loop."""
    A, B, F = open_loop(model, h_s, drag_1_s, gains)
    radius = _radius(A, B, F)
    if not radius < 1.0:
        return Margins(1.0, 1.0, 0.0, np.nan, *least_damping(A, B, F, h_s), radius)
    upper, lower = gain_margins(A, B, F)
    delay, wc = delay_margin(A, B, F, h_s)
    zeta, wn = least_damping(A, B, F, h_s)
    return Margins(upper, lower, delay, wc, zeta, wn, radius)


#: the factors by which ``train`` raises the horizontal axes' input weight R when a law misses the
#: :class:`Requirement` (the outer loop's bandwidth falls roughly as R^-1/4 on the e_v weight's pole)
R_FACTORS = (1.0, 2.0, 4.0, 8.0, 16.0)


def axis_gains(K: FloatArray, K_rest: FloatArray, axis: int) -> list[float]:
    """``[K_p, K_v, K_a, K_adot]`` of one horizontal axis from a commanded law's ``linear_gains()``."""
    return [float(K[axis, 2 * axis]), float(K[axis, 2 * axis + 1]), float(K_rest[axis, 2 * axis]),
            float(K_rest[axis, 2 * axis + 1])]


def law_margins(linear_gains: tuple[FloatArray, FloatArray], models: list[InnerModel], h_s: float,
                drag_1_s: float) -> list[Margins]:
    """:func:`axis_margins` of north and east (``models`` in that order; ``linear_gains`` the law's ``(K, K_rest)``)."""
    K, K_rest = linear_gains
    return [axis_margins(model, h_s, drag_1_s, axis_gains(K, K_rest, axis)) for axis, model in enumerate(models)]

"""The stub's PX4-profile inner loop two ways: linearised from its parameters (route a) and identified from a
noise-free in-process simulation of the engine (route b); both projected onto the learner's 2-state model.

Route b flies the real engine (``sitl_stub.engine.Engine``, SIH plant, PX4 controllers, allocation) with
real SET_ATTITUDE_TARGET frames every 10 ms, the estimator's errors and gyro noise switched off
(``ErrorModel(scale=0)``; the gyro filter stays), and measures the frequency response angle / set-point
at the lines of ``inner_loop.FIT_LINES`` by the DFT over whole periods of a multisine set-point.

    python tools/px4_inner_loop.py [STUB.toml]
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Mapping

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ddpi_mav.quad import inner_loop  # noqa: E402
from sitl_stub import quat  # noqa: E402
from sitl_stub.engine import Engine  # noqa: E402
from sitl_stub.estimate import ErrorModel, Px4Estimator  # noqa: E402
from sitl_stub.params import VehicleParams  # noqa: E402
from tools.px4_scenarios import MASK_ATTITUDE, Driver  # noqa: E402

AMPLITUDE_RAD = 0.004  # per line: RMS set-point ~0.01 rad, peak ~0.03 rad (small-angle: sin error ~1e-4)


class QuietDriver(Driver):
    """A Driver on any vehicle (a stub TOML's) with the estimate's errors and the gyro noise off."""

    def __init__(self, vehicle: VehicleParams, overrides: Mapping[str, float] | None = None, seed: int = 0,
                 physics_rate_hz: float = 500.0) -> None:
        from pymavlink.dialects.v20 import common as mavlink2

        self.engine = Engine(vehicle, seed=seed, param_overrides=overrides or {}, physics_rate_hz=physics_rate_hz)
        quiet = Px4Estimator(seed, inner_loop.PX4_TICK_S, ErrorModel(scale=0.0))
        self.engine.parts.sensors = self.engine.sensors = quiet
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.steps = int(round(0.01 / self.engine.dt_s))


def _setpoint(t: float, axis: int) -> float:
    """Multisine angle set-point (rad) at ``t``: Schroeder phases, one line per FIT_LINES entry."""
    lines = np.asarray(inner_loop.FIT_LINES, float)
    phase = -math.pi * np.arange(len(lines)) * (np.arange(len(lines)) + 1) / len(lines)
    return float(AMPLITUDE_RAD * np.sin(2 * math.pi * lines * t / inner_loop.FIT_PERIOD_S + phase).sum())


def identify(vehicle: VehicleParams, axis: str = "roll", overrides: Mapping[str, float] | None = None,
             settle_s: float = 3.0, periods: int = 1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(w rad/s, G)`` angle / set-point of ``axis`` from the engine, on PX4's tick, noise-free (route b)."""
    k = inner_loop.AXES.index(axis)
    d = QuietDriver(vehicle, overrides, seed)
    d.hover_at(settle_s=1.0)
    e, mav = d.engine, d.mav
    hover = e.vehicle.hover_thrust
    ticks = int(round(inner_loop.PX4_TICK_S / e.dt_s))
    per_period = int(round(inner_loop.FIT_PERIOD_S / 0.01))
    rows: list[tuple[float, float]] = []
    settle = int(round(settle_s / 0.01))
    for n in range(settle + periods * per_period):
        angle = _setpoint(n * 0.01, k)
        euler = (angle, 0.0, 0.0) if k == 0 else (0.0, angle, 0.0)
        msg = mav.set_attitude_target_encode(0, 1, 1, MASK_ATTITUDE, quat.from_euler(*euler), 0, 0, 0,
                                             hover / math.cos(angle))
        e.receive(msg.pack(mav))
        if n == 0:
            d.offboard()
        for _ in range(d.steps):
            tick = e.step_index % ticks == 0
            x = e.plant.x
            e.step()
            if tick and n >= settle:
                sp = quat.to_euler(e.autopilot.active_target.q_wxyz)[k]
                rows.append((sp, quat.to_euler(x[6:10])[k]))
        e.outbox.clear()
    data = np.array(rows)
    bins = np.asarray(inner_loop.FIT_LINES) * periods
    U, Y = np.fft.rfft(data[:, 0])[bins], np.fft.rfft(data[:, 1])[bins]
    return inner_loop.fit_lines_rad_s(), Y / U


def both_routes(vehicle: VehicleParams, overrides: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Per axis: responses and fits of route a (linearised) and route b (identified from the engine)."""
    out = {}
    for axis in inner_loop.AXES:
        w = inner_loop.fit_lines_rad_s()
        G_a = inner_loop.linear_attitude_loop(inner_loop.px4_loop_parameters(vehicle, axis, overrides)).response(w)
        _, G_b = identify(vehicle, axis, overrides)
        out[axis] = {"w": w, "G_a": G_a, "G_b": G_b, "max_rel_diff": float(np.max(np.abs(G_a - G_b) / np.abs(G_a))),
                     **{f"{name}_{route}": inner_loop.fit_second_order(w, G, dead) for route, G in (("a", G_a), ("b", G_b))
                        for name, dead in (("fit", True), ("free", False))}}
    return out


def main(argv: list[str]) -> int:
    vehicle = VehicleParams.from_toml(argv[0]) if argv else VehicleParams.for_profile("px4")
    for axis, r in both_routes(vehicle).items():
        print(f"{axis}: max |G_a - G_b| / |G_a| over {len(r['w'])} lines {r['w'][0]:.2f}-{r['w'][-1]:.1f} rad/s: "
              f"{r['max_rel_diff']:.2e}")
        for route in ("a", "b"):
            f, z = r[f"fit_{route}"], r[f"free_{route}"]
            print(f"  route {route}: wn {f.wn_rad_s:.3f} rad/s, zeta {f.zeta:.4f}, dead time {f.dead_time_s * 1000:.2f} ms "
                  f"(misfit {f.residual:.3f}); delay-free: wn {z.wn_rad_s:.3f}, zeta {z.zeta:.4f} (misfit {z.residual:.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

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

from ddpi_mav.yardstick import px4_inner_loop as inner_loop  # noqa: E402  (route a: the linearised loop)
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


def exact_flight(loop: inner_loop.LinearLoop, drag: float, seconds: float = 60.0, amp: float = 0.02, seed: int = 0,
                 omega_rad_s: np.ndarray | None = None, thrust_modulation: float = 0.0):
    """``(t, X, U)`` of one horizontal axis on the higher-order linear plant (the lifted attitude loop, its dead
    time, drag), noise-free, under collect's PD behaviour policy (4, 4) with 20 sines of ``amp`` m/s^2 on the
    spiral's circle (2 m, 0.5 rad/s); sampled and commanded every tick (4 ms). ``omega_rad_s``: the sines'
    frequencies (default 20 drawn uniformly in 0.5-10 rad/s with ``seed``). ``thrust_modulation``: the thrust's
    relative RMS change by a down-axis exploration (20 sines in 1-7 rad/s): the acceleration is thrust x tilt, the
    loop tracks the tilt the set-point asks for at the current thrust (docs/autopilot_loop.md section 10)."""
    from ddpi_mav.quad import commanded_state
    from ddpi_mav.quad.cascade import GRAVITY_M_S2 as g

    h, w = loop.h_s, 0.5
    om = np.random.default_rng(seed).uniform(0.5, 10.0, 20) if omega_rad_s is None else np.asarray(omega_rad_s, float)
    n = int(round(seconds / h))
    t = np.arange(n) * h
    pv = np.array([0.0, 1.0])  # start on the reference's velocity (2 m x 0.5 rad/s), 0 m off
    z = np.zeros(loop.A.shape[0])
    X, U = np.zeros((n, commanded_state.WIDTH)), np.zeros((n, 3))
    om_z = np.random.default_rng(seed + 100).uniform(1.0, 7.0, 20)
    for k in range(n):
        p_d, v_d, a_d = 2 * np.sin(w * t[k]), 2 * w * np.cos(w * t[k]), -2 * w * w * np.sin(w * t[k])
        m = 1.0 + thrust_modulation * np.sin(om_z * t[k]).sum() / np.sqrt(10.0)  # thrust / hover thrust
        a, adot = g * m * loop.C @ z, g * m * loop.D @ z
        X[k, [0, 1, 6, 7, 12, 13]] = [pv[0] - p_d, pv[1] - v_d, a, adot, v_d, a_d]
        U[k, 0] = -4.0 * (pv[0] - p_d) - 4.0 * (pv[1] - v_d) + amp * np.sin(om * t[k]).sum()
        pv = pv + h * np.array([pv[1] + 0.5 * h * (a - drag * pv[1]), a - drag * pv[1]])
        z = loop.A @ z + loop.B * (U[k, 0] / (g * m))
    return t, X, U


def learner_on_exact_data(vehicle: VehicleParams, seconds: float = 60.0, amp: float = 0.02,
                          omega_rad_s: np.ndarray | None = None, thrust_modulation: float = 0.0) -> dict[str, Any]:
    """What policy iteration (least squares, no noise) learns on :func:`exact_flight` (the east axis's loop),
    against the yardstick's K* of both projections (``omega_rad_s``: the exploration's frequencies)."""
    from ddpi_mav.learn import Trajectory
    from ddpi_mav.quad.loop_settings import DEFAULTS, settings_with
    from ddpi_mav.training.autopilot_loop.fit import fit_axis
    from ddpi_mav.yardstick import commanded_loop

    drag = vehicle.drag_linear_n_s_m / vehicle.total_mass_kg
    loop = inner_loop.linear_attitude_loop(inner_loop.px4_loop_parameters(vehicle, "roll"))
    t, X, U = exact_flight(loop, drag, seconds, amp, omega_rad_s=omega_rad_s, thrust_modulation=thrust_modulation)
    settings = settings_with(DEFAULTS["position"], estimator="ols")
    law = fit_axis([Trajectory(t, X, U)], settings, (np.full(3, 4.0), np.full(3, 4.0)), 0,
                                 lambda m: None)
    K, K_rest = law.linear_gains()
    learned = np.array([K[0, 0], K[0, 1], K_rest[0, 0], K_rest[0, 1]])
    w = inner_loop.fit_lines_rad_s()
    G = loop.response(w)
    out = {"learned": learned, "iterations": law.iterations, "converged": law.converged}
    for name, dead in (("free", False), ("dead", True)):
        f = inner_loop.fit_second_order(w, G, dead)
        k = np.array(commanded_loop.axis_optimum(f.wn_rad_s, f.zeta, drag, settings, 0, None)["K"])
        out[name] = (k, float(np.linalg.norm(learned - k) / np.linalg.norm(k)))
    return out


def best_high_order_feedback(vehicle: VehicleParams) -> dict[str, Any]:
    """The [K_p, K_v, K_a, K_adot] of least discounted cost on the higher-order loop (east axis, its dead time) for
    initial errors e_p = 1 m and e_v = 1 m/s (sum of the two costs; the answer depends on that choice: it is an
    output-feedback problem, not an ARE), against K* of the delay-free projection."""
    from scipy.optimize import minimize

    from ddpi_mav.quad.loop_settings import DEFAULTS
    from ddpi_mav.yardstick import commanded_loop

    settings = DEFAULTS["position"]
    drag = vehicle.drag_linear_n_s_m / vehicle.total_mass_kg
    loop = inner_loop.linear_attitude_loop(inner_loop.px4_loop_parameters(vehicle, "roll"))
    Q = np.diag([*settings.Q_e[:2], *settings.q_inner])

    def cost(K: np.ndarray) -> float:
        M, S, F = commanded_loop.closed_loop_high_order(loop, drag, K)
        starts = np.eye(M.shape[0])[:2]
        return sum(commanded_loop.discounted_cost(M, S, F, Q, 1.0, settings.discount, loop.h_s, x0) for x0 in starts)

    w = inner_loop.fit_lines_rad_s()
    free = inner_loop.fit_second_order(w, loop.response(w), with_dead_time=False)
    k_star = np.array(commanded_loop.axis_optimum(free.wn_rad_s, free.zeta, drag, settings, 1, None)["K"])
    best = minimize(cost, k_star, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 4000})
    return {"K_best": best.x, "cost_best": float(best.fun), "K_star": k_star, "cost_K_star": cost(k_star),
            "distance": float(np.linalg.norm(best.x - k_star) / np.linalg.norm(k_star))}


def main(argv: list[str]) -> int:
    vehicle = VehicleParams.from_toml(argv[0]) if argv else VehicleParams.for_profile("px4")
    for axis, r in both_routes(vehicle).items():
        print(f"{axis}: max |G_a - G_b| / |G_a| over {len(r['w'])} lines {r['w'][0]:.2f}-{r['w'][-1]:.1f} rad/s: "
              f"{r['max_rel_diff']:.2e}")
        for route in ("a", "b"):
            f, z = r[f"fit_{route}"], r[f"free_{route}"]
            print(f"  route {route}: wn {f.wn_rad_s:.3f} rad/s, zeta {f.zeta:.4f}, dead time {f.dead_time_s * 1000:.2f} ms "
                  f"(misfit {f.residual:.3f}); delay-free: wn {z.wn_rad_s:.3f}, zeta {z.zeta:.4f} (misfit {z.residual:.3f})")
    b = best_high_order_feedback(vehicle)
    print(f"best 4-state feedback on the higher-order loop (initial e_p = 1 m and e_v = 1 m/s): "
          f"K {np.round(b['K_best'], 4).tolist()}, cost {b['cost_best']:.2f}; K* {np.round(b['K_star'], 4).tolist()} costs "
          f"{b['cost_K_star']:.2f} ({b['cost_K_star'] / b['cost_best'] - 1:+.2%}) and is {b['distance']:.1%} away")
    for seconds, amp in ((60.0, 0.02), (120.0, 0.35)):
        r = learner_on_exact_data(vehicle, seconds, amp)
        print(f"policy iteration on noise-free data of the higher-order loop ({seconds:.0f} s, 20 sines of {amp} m/s^2): "
              f"K {np.round(r['learned'], 4).tolist()} ({r['iterations']} iterations); relative error vs K* "
              f"(delay-free projection) {r['free'][1]:.2e}, vs K* (dead-time projection) {r['dead'][1]:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

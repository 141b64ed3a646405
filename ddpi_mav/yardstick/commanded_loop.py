"""Model-based yardstick of the commanded formulation: the optimum for the same cost on the augmented plant.

Per horizontal axis the learner's plant (docs/autopilot_loop.md sections 1 and 3) on
``X = [e_p, e_v, a, adot, v_d, a_d, 1]`` is ``e_p' = e_v``, ``e_v' = a - d e_v - d v_d - a_d + c``,
``a'' = wn^2 (u_c - a) - 2 zeta wn a'``, the reference a known oscillator ``v_d' = a_d``,
``a_d' = -w^2 v_d`` at the trajectory's rate ``w``, and the constant ``1`` carrying the offset
``c`` (the stub's wind through its drag). The inner loop ``(wn, zeta)`` is the stub's px4 profile's
attitude loop projected onto 2 states (:mod:`ddpi_mav.yardstick.px4_inner_loop`); the optimum is the discounted
ARE (:func:`ddpi_mav.learn.discounted_lqr`) with the trainer's ``Q_e``, ``q_inner``, ``R`` and lambda.

It is a projection: the true loop has ~10 states and a dead time, on which the best 4-state feedback
is not an ARE solution. :func:`high_order_check` gives the stability and cost of ``K*`` on the
higher-order linear model (the lifted attitude loop with its dead time) as a sanity figure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm, solve_discrete_lyapunov

from ddpi_mav.learn import discounted_lqr
from ddpi_mav.quad.cascade import GRAVITY_M_S2
from ddpi_mav.quad.loop_settings import LoopSettings
from ddpi_mav.yardstick import px4_inner_loop
from ddpi_mav.yardstick.realised_loops import model_law, position_model, relative_error
from ddpi_mav.yardstick.stub_params import StubModel

FloatArray = NDArray[np.float64]
#: the reference counts as one oscillator when a_d' = -w^2 v_d explains its acceleration's rate to this fraction
OSCILLATOR_RTOL = 0.05


def reference_rate(v_d: FloatArray, a_d: FloatArray, t_s: FloatArray) -> tuple[float | None, str]:
    """Rate ``w`` (rad/s) of a reference with ``a_d' = -w^2 v_d`` on one axis's samples, or None and why not."""
    v, a, t = (np.asarray(x, float) for x in (v_d, a_d, t_s))
    if len(t) < 5 or float(np.ptp(v)) < 1e-6:
        return None, "the reference velocity is constant: no oscillator, feed-forward not compared"
    rate = np.gradient(a, t)
    w2 = -float(v @ rate) / float(v @ v)
    misfit = float(np.linalg.norm(rate + w2 * v) / max(np.linalg.norm(rate), 1e-300))
    if w2 <= 0 or misfit > OSCILLATOR_RTOL:
        return None, (f"the reference is not one oscillator (a_d' = -w^2 v_d misfit {misfit:.2f}): "
                      "feed-forward not compared")
    return math.sqrt(w2), f"reference rate {math.sqrt(w2):.4f} rad/s (oscillator misfit {misfit:.1e})"


def axis_system(wn: float, zeta: float, drag: float, w_ref: float, offset: float) -> tuple[FloatArray, FloatArray]:
    """``(A, B)`` of one horizontal axis on ``[e_p, e_v, a, adot, v_d, a_d, 1]``, input ``u_c`` (m/s^2)."""
    A = np.zeros((7, 7))
    A[0, 1] = 1.0
    A[1, 1:7] = [-drag, 1.0, 0.0, -drag, -1.0, offset]
    A[2, 3] = 1.0
    A[3, 2:4] = [-wn**2, -2.0 * zeta * wn]
    A[4, 5], A[5, 4] = 1.0, -w_ref**2
    B = np.zeros((7, 1))
    B[3, 0] = wn**2
    return A, B


def axis_optimum(wn: float, zeta: float, drag: float, settings: LoopSettings, axis: int, w_ref: float | None,
                 offset: float = 0.0) -> dict[str, Any]:
    """The discounted-ARE law of one axis: feedback ``K*`` on ``[e_p, e_v, a, adot]``, feed-forward on
    ``[v_d, a_d]`` (None without a reference rate), constant input (m/s^2), value block and poles."""
    A, B = axis_system(wn, zeta, drag, 0.0 if w_ref is None else w_ref, offset)
    q_e = np.asarray(settings.Q_e, float)
    Q = np.diag([q_e[2 * axis], q_e[2 * axis + 1], *settings.q_inner, 0.0, 0.0, 0.0])
    R = settings.R_matrix()[axis, axis]
    K, P = discounted_lqr(A, B, Q, [[R]], settings.discount)
    k = K[0]
    return {"K": k[:4].tolist(), "feedforward": None if w_ref is None else k[4:6].tolist(), "constant_m_s2": 0.0 - float(k[6]),
            "P_error": P[:4, :4].tolist(),
            "poles_rad_s": [[float(p.real), float(p.imag)] for p in np.linalg.eigvals((A - B @ K)[:4, :4])]}


def closed_loop_high_order(loop: px4_inner_loop.LinearLoop, drag: float, gains: Any,
                           gravity_m_s2: float = GRAVITY_M_S2) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(M, S, F)``: ``xi+ = M xi`` of ``u = -K [e_p, e_v, a, adot]`` on the lifted attitude loop at its tick
    (``a = g angle``, ``adot = g rate``, ``u_c = g set-point``), ``[e_p, e_v, a, adot] = S xi``, ``u = F xi``."""
    h, n = loop.h_s, loop.A.shape[0]
    pv = expm(np.array([[0.0, 1.0, 0.0], [0.0, -drag, 1.0], [0.0, 0.0, 0.0]]) * h)  # a held over the tick
    S = np.zeros((4, 2 + n))
    S[0, 0] = S[1, 1] = 1.0
    S[2, 2:] = gravity_m_s2 * loop.C
    S[3, 2:] = gravity_m_s2 * loop.D
    F = -np.asarray(gains, float) @ S
    M = np.zeros((2 + n, 2 + n))
    M[:2, :2] = pv[:2, :2]
    M[:2, 2:] = np.outer(pv[:2, 2], gravity_m_s2 * loop.C)
    M[2:, 2:] = loop.A
    M[2:] += np.outer(loop.B, F / gravity_m_s2)
    return M, S, F


def discounted_cost(M: FloatArray, S: FloatArray, F: FloatArray, Q: FloatArray, R: float, discount: float, h_s: float,
                    x0: FloatArray) -> float:
    """``sum_k e^{-lambda k h} h (x'Qx + R u^2)`` from ``xi_0 = x0`` (inf if unstable under the discount)."""
    gamma = math.exp(-discount * h_s)
    if np.abs(np.linalg.eigvals(M)).max() * math.sqrt(gamma) >= 1.0:
        return math.inf
    W = h_s * (S.T @ Q @ S + R * np.outer(F, F))
    P = solve_discrete_lyapunov(math.sqrt(gamma) * M.T, W)
    return float(x0 @ P @ x0)


def high_order_check(loop: px4_inner_loop.LinearLoop, drag: float, gains: Any, settings: LoopSettings, axis: int,
                     P_error: Any) -> dict[str, float]:
    """Spectral radius of ``K`` on the higher-order model (``loop`` with its dead time) and its discounted cost
    from ``e_p = 1 m`` against the 2-state model's value ``P*[0, 0]`` (the ARE's promise)."""
    M, S, F = closed_loop_high_order(loop, drag, gains)
    q_e = np.asarray(settings.Q_e, float)
    Q = np.diag([q_e[2 * axis], q_e[2 * axis + 1], *settings.q_inner])
    x0 = np.zeros(M.shape[0])
    x0[0] = 1.0
    cost = discounted_cost(M, S, F, Q, float(settings.R_matrix()[axis, axis]), settings.discount, loop.h_s, x0)
    return {"spectral_radius": float(np.abs(np.linalg.eigvals(M)).max()), "cost_e_p_1m": cost,
            "model_value_e_p_1m": float(np.asarray(P_error)[0][0])}


def _reference_rates(data: list[Any]) -> list[tuple[float | None, str]]:
    """Per horizontal axis the reference's oscillator rate over the tracking segments of every log."""
    out = []
    for axis in (0, 1):
        picks = [(d.t_ref_s[m], d.ref_v_ned_m_s[m, axis], d.ref_a_ned_m_s2[m, axis]) for d in data for a, b in d.segments
                 for m in [(d.t_ref_s >= a) & (d.t_ref_s <= b)] if m.sum() >= 5]
        if not picks:
            out.append((None, "no reference samples in the tracking segments: feed-forward not compared"))
            continue
        fits = [reference_rate(v, acc, t) for t, v, acc in picks]
        rates = [w for w, _ in fits if w is not None]
        out.append(fits[0] if len(rates) != len(fits) or np.ptp(rates) > 1e-3 * max(rates) else
                   (float(np.mean(rates)), fits[0][1]))
    return out


def _inner_models(stub: StubModel) -> dict[str, dict[str, Any]]:
    """Per horizontal axis: the lifted loop and its projections (with and without the dead time)."""
    w = px4_inner_loop.fit_lines_rad_s()
    out = {}
    for axis_name, loop_axis in (("north", "pitch"), ("east", "roll")):
        loop = px4_inner_loop.linear_attitude_loop(px4_inner_loop.px4_loop_parameters(stub.vehicle, loop_axis, stub.overrides,
                                                                              stub.physics_rate_hz))
        G = loop.response(w)
        out[axis_name] = {"loop": loop, "dead": px4_inner_loop.fit_second_order(w, G),
                          "free": px4_inner_loop.fit_second_order(w, G, with_dead_time=False)}
    return out


def compare_commanded(law: Any, stub: StubModel, settings: LoopSettings, data: list[Any]) -> tuple[dict, list[str]]:
    """Learned vs model-based gains of a commanded-formulation position law; ``(result, lines to print)``.

    The optimum's inner model is the projection the learner's data obey: without the dead-time shift (the
    default) the delay-free 2-state fit, with it the fit with the dead time removed."""
    v = stub.vehicle
    drag = v.drag_linear_n_s_m / v.total_mass_kg
    models, rates = _inner_models(stub), _reference_rates(data)
    use = "dead" if settings.shift_dead_time else "free"
    result: dict[str, Any] = {"inner_projection": use, "drag_1_s": drag, "axes": {}}
    lines = [f"position loop: model-based yardstick (the stub's {v.profile} profile; discounted ARE of the augmented plant, "
             f"Q_e {list(settings.Q_e)[:2]}, q_inner {list(settings.q_inner)}, R {settings.R_matrix()[0, 0]:g}, lambda "
             f"{settings.discount:g}; drag {drag:.3f} 1/s):"]
    for axis, name in enumerate(("north", "east")):
        entry = _axis_entry(law, axis, name, models[name], use, rates[axis], drag * v.wind_ned_m_s[axis], drag, settings)
        result["axes"][name] = entry
        lines += _axis_lines(name, entry, models[name][use], models[name]["dead"], use)
    K = law.feedback_gain()
    K_down = model_law(position_model(v), settings).K[2, 4:6]
    result["axes"]["down"] = {"K_learned": K[2, 4:6].tolist(), "K_model": K_down.tolist(),
                              "relative_error": relative_error(K[2, 4:6], K_down)}
    lines.append(f"  down (realised input, double integrator with drag): learned {_fmt(K[2, 4:6])}, model {_fmt(K_down)}, "
                 f"relative error {result['axes']['down']['relative_error']:.2e}")
    return result, lines


def _axis_entry(law: Any, axis: int, name: str, m: dict, use: str, rate: tuple[float | None, str], offset: float,
                drag: float, settings: LoopSettings) -> dict[str, Any]:
    """One horizontal axis: learned and optimal gains, the other projection's, the higher-order check."""
    inner, other = m[use], m["free" if use == "dead" else "dead"]
    w_ref, note = rate
    opt = axis_optimum(inner.wn_rad_s, inner.zeta, drag, settings, axis, w_ref, offset)
    alt = axis_optimum(other.wn_rad_s, other.zeta, drag, settings, axis, w_ref, offset)
    K, K_rest = law.linear_gains()
    k_l = np.array([K[axis, 2 * axis], K[axis, 2 * axis + 1], K_rest[axis, 2 * axis], K_rest[axis, 2 * axis + 1]])
    ff_l = [float(K_rest[axis, 6 + 2 * axis]), float(K_rest[axis, 7 + 2 * axis])]
    entry = {"K_learned": k_l.tolist(), "K_model": opt["K"], "relative_error": relative_error(k_l, np.array(opt["K"])),
             "inner_model": {**inner.describe(), "projected_without_dead_time": use == "free"},
             "dead_time_fit": m["dead"].describe(), "reference": note, "model_poles_rad_s": opt["poles_rad_s"],
             "other_projection_K": alt["K"], "projection_spread": relative_error(alt["K"], np.array(opt["K"])),
             "constant_learned_m_s2": float(law.diagnostics.get("axes", {}).get(name, {}).get("constant_input_m_s2", 0.0)),
             "constant_model_m_s2": opt["constant_m_s2"],
             "high_order": high_order_check(m["loop"], drag, opt["K"], settings, axis, opt["P_error"])}
    if opt["feedforward"] is not None:
        full_l, full_m = np.concatenate([k_l, ff_l]), np.array(opt["K"] + opt["feedforward"])
        entry.update(feedforward_learned=ff_l, feedforward_model=opt["feedforward"],
                     relative_error_with_feedforward=relative_error(full_l, full_m))
    return entry


def _fmt(values: Any) -> str:
    return "[" + ", ".join(f"{x:.4f}" for x in np.asarray(values, float)) + "]"


def _axis_lines(name: str, e: dict, inner: px4_inner_loop.SecondOrder, dead: px4_inner_loop.SecondOrder, use: str) -> list[str]:
    ho = e["high_order"]
    how = "delay-free 2-state projection (the input is not shifted)" if use == "free" else "projection, dead time removed"
    out = [f"  {name}: inner loop linearised from the stub's parameters: wn {dead.wn_rad_s:.3f} rad/s, zeta {dead.zeta:.4f}, "
           f"dead time {dead.dead_time_s * 1000:.1f} ms (misfit {dead.residual:.3f}); the optimum uses the {how}: "
           f"wn {inner.wn_rad_s:.3f}, zeta {inner.zeta:.4f}; {e['reference']}",
           f"    K on [e_p, e_v, a, adot]: learned {_fmt(e['K_learned'])}",
           f"                              model   {_fmt(e['K_model'])}  relative error {e['relative_error']:.2e} "
           f"(the other projection's K* is {e['projection_spread']:.1e} away)"]
    if "feedforward_model" in e:
        out.append(f"    feed-forward on [v_d, a_d]: learned {_fmt(e['feedforward_learned'])}, model "
                   f"{_fmt(e['feedforward_model'])}; relative error of all six {e['relative_error_with_feedforward']:.2e}")
    out.append(f"    constant input: learned {e['constant_learned_m_s2']:+.3f}, model {e['constant_model_m_s2']:+.3f} m/s^2 "
               "(the model knows the stub's wind, not the estimate's biases)")
    out.append(f"    K* on the higher-order loop with its dead time: spectral radius {ho['spectral_radius']:.5f}"
               f" ({'stable' if ho['spectral_radius'] < 1 else 'UNSTABLE'}), discounted cost from e_p = 1 m "
               f"{ho['cost_e_p_1m']:.2f} vs the 2-state value {ho['model_value_e_p_1m']:.2f}")
    return out

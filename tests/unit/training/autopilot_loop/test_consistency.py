"""Consistent position-loop data (ddpi_mav.training.autopilot_loop.consistency): the observer and the high-pass against exact answers."""

from __future__ import annotations

import numpy as np
from scipy.signal import lsim

from ddpi_mav.training.autopilot_loop import consistency

H = 0.008
T = np.arange(0.0, 40.0, H)


def _axis(drag=1.0, offset=0.3):
    """An exact axis: e_v' = a - d (e_v + v_d) + c - a_d with a smooth a and a circle reference (w 0.5 rad/s)."""
    a = 0.4 * np.sin(2.1 * T) + 0.2 * np.sin(5.3 * T + 1.0)
    v_d, a_d = 1.5 * np.cos(0.5 * T), -0.75 * np.sin(0.5 * T)
    drive = a - drag * v_d + offset - a_d
    sys = (np.array([[0.0, 1.0], [0.0, -drag]]), np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1)))
    x = lsim(sys, drive, T, X0=[0.1, -0.2], interp=True)[2]
    return x[:, 0], x[:, 1], a, v_d, a_d


def test_observer_integrates_the_acceleration_and_follows_slow_estimate_errors_only():
    e_p, e_v, a, v_d, a_d = _axis()
    slow = 0.3 * np.sin(0.05 * T) + 0.2  # an estimator's slow position error (m)
    fast = 0.05 * np.sign(np.sin(7.0 * T))  # and a fast one: square wave (m)
    p_hat, v_hat = consistency.consistent_errors(T, e_p + slow + fast, e_v, a, v_d, a_d, 1.0, 0.3, 1.0)  # poles -1, -1
    assert np.max(np.abs(np.diff(p_hat) / H - 0.5 * (v_hat[1:] + v_hat[:-1]))) < 1e-9  # p' = v exactly (trapezoid)
    late = T > 10.0  # after the observer's transient
    err = p_hat[late] - (e_p + slow)[late]  # the slow error is followed (0.45 m RMS), the fast one not (0.05 m)
    assert np.sqrt(np.mean(err**2)) < 0.02  # measured 0.015: the lag behind the slow error's rate, k2 / k1 * 0.015 m/s
    same_p, same_v = consistency.consistent_errors(T, e_p, e_v, a, v_d, a_d, 1.0, 0.3, 0.0)
    assert np.array_equal(same_p, e_p) and np.array_equal(same_v, e_v)


def test_highpass_commutes_with_the_axis_dynamics_and_removes_constants():
    e_p, e_v, a, v_d, a_d = _axis(offset=0.0)
    X = np.stack([e_p, e_v, a, v_d, a_d], axis=1)
    F = consistency.highpass_zero_phase(T, X, 1.0)
    keep = consistency.edge_trim(T, 1.0)
    inner = (T > 10.0) & (T < 30.0)  # the padding's transient has decayed
    resid = np.gradient(F[:, 1], H) - (F[:, 2] + 1.0 * (-F[:, 1] - F[:, 3]) - F[:, 4])  # e_v' = a - d v - a_d, filtered
    assert np.sqrt(np.mean(resid[inner] ** 2)) < 2e-3 * np.sqrt(np.mean(F[inner, 2] ** 2))
    assert np.sqrt(np.mean(resid[keep] ** 2)) < 0.1 * np.sqrt(np.mean(F[keep, 2] ** 2))
    assert abs(consistency.highpass_zero_phase(T, np.full(len(T), 3.0), 1.0)).max() < 1e-6
    margin = consistency.EDGE_TIME_CONSTANTS / 1.0
    assert np.array_equal(keep, (T >= margin) & (T <= T[-1] - margin))


def test_edge_trim_drops_the_padding_transient_of_a_slow_reference():
    """A 1 m/s circle at 0.5 rad/s keeps |H|^2 = 1/17 through the 1 rad/s high-pass; on the kept samples the filtered
    velocity is that steady state to 5 % of its amplitude whatever the phase (measured 4.5 %; at 2 time constants 92 %,
    at 4 13 %)."""
    w, g = 0.5, 0.5**4 / (1.0 + 0.5**4)
    keep = consistency.edge_trim(T, 1.0)
    for phase in np.linspace(0.0, np.pi, 7):
        v_d = np.cos(w * T + phase)
        off = np.abs(consistency.highpass_zero_phase(T, v_d, 1.0) - g * v_d)[keep]
        assert off.max() < 0.05 * g, (phase, off.max() / g)


def _piece(rms: float, band: tuple[float, float] | None):
    """What :func:`consistency.wants_consistent` reads of a piece: the held exploration and its frequencies."""
    from types import SimpleNamespace

    omega = None if band is None else np.random.default_rng(0).uniform(*band, size=(3, 20))
    return SimpleNamespace(exploration=np.full((100, 3), rms), exploration_omega_rad_s=omega)


def test_consistent_data_auto_turns_on_for_weak_exploration_or_exploration_above_the_highpass():
    from types import SimpleNamespace

    import pytest

    from ddpi_mav.errors import ConfigError
    from ddpi_mav.training.autopilot_loop.consistency import wants_consistent

    gain = SimpleNamespace(residual_rms_m_s2=0.32)
    cases = {(0.068, (0.5, 10.0)): True,  # the shared 60 s PX4 logs: weaker than the estimates' inconsistency
             (1.14, (0.5, 10.0)): False,  # collect_long: strong, and partly below the high-pass
             (0.70, (1.0, 7.0)): True,  # collect --inner autopilot's default: all of it above 1 rad/s
             (0.70, None): False}  # no frequencies in the metadata: the RMS rule alone
    for (rms, band), expected in cases.items():
        use, why = wants_consistent([_piece(rms, band)], gain, "auto", highpass_rad_s=1.0)
        assert use is expected and ("on" if expected else "off") in why, why
    assert wants_consistent([_piece(0.70, (1.0, 7.0))], gain, "auto", highpass_rad_s=1.5)[0] is False
    assert wants_consistent([_piece(0.70, (1.0, 7.0))], gain, "off")[0] is False
    with pytest.raises(ConfigError):
        wants_consistent([_piece(0.70, (1.0, 7.0))], gain, "maybe")


def test_segments_too_short_for_the_highpass_edges_are_left_out_and_none_is_an_error():
    from types import SimpleNamespace

    import pytest

    from ddpi_mav.errors import DataError
    from ddpi_mav.learn.trajectory import Trajectory
    from ddpi_mav.training.autopilot_loop.consistency import consistent

    def segment(duration_s: float) -> Trajectory:
        t = np.arange(0.0, duration_s, H)
        X = np.zeros((len(t), 18))
        X[:, 6] = 0.4 * np.sin(2.1 * t)  # a_n
        return Trajectory(t, X, np.zeros((len(t) - 1, 3)))

    gain = SimpleNamespace(drag_1_s=(1.0, 1.0), offset_m_s2=(0.0, 0.0, 0.0))
    margin = consistency.EDGE_TIME_CONSTANTS / 1.0
    short, long = segment(2 * margin - 1.0), segment(2 * margin + 10.0)
    out, kept = consistent([short, long, short], gain, 0.2, 1.0)
    assert kept == [1] and len(out) == 1 and out[0].t[0] >= margin and out[0].t[-1] <= long.t[-1] - margin
    with pytest.raises(DataError, match="long enough"):
        consistent([short], gain, 0.2, 1.0)

"""``collect``'s default exploration per inner mode: the flags resolve to the right signal, its spectrum and size."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddpi_mav.cli import build_parser
from ddpi_mav.commands import collect as collect_cmd
from ddpi_mav.quad.reference import Spiral

SPIRAL_RATE_RAD_S = Spiral().rate_rad_s  # collect's default reference
PX4_ATTITUDE_WN_RAD_S = 11.0  # the px4 profile's attitude loop (docs/autopilot_loop.md)


def exploration(*flags: str):
    parser, module = build_parser("collect")
    args = parser.parse_args(["--connect", "udpin://127.0.0.1:0", "-o", "x.mcap", *flags])
    return module.exploration_from_args(args)


def power_band(signal: np.ndarray, dt_s: float, lo: float, hi: float) -> float:
    """Fraction of the signal's power (Hann-windowed periodogram) at angular frequencies in [lo, hi] rad/s."""
    p = np.abs(np.fft.rfft((signal - signal.mean()) * np.hanning(signal.size))) ** 2
    w = 2 * math.pi * np.fft.rfftfreq(signal.size, dt_s)
    return float(p[(w >= lo) & (w <= hi)].sum() / p.sum())


def test_autopilot_default_is_larger_and_between_the_spiral_and_the_attitude_loop():
    e = exploration("--inner", "autopilot")
    d = collect_cmd.AUTOPILOT
    assert e.position.count == d.count and e.position.amplitude == (d.pos_amp_m_s2, d.pos_amp_m_s2, d.down_amp_m_s2)
    t = np.arange(0.0, 60.0, 0.01)  # one default collect at 100 Hz
    u = e.position(t)
    rms = np.sqrt(np.mean(u**2, axis=0))
    np.testing.assert_allclose(rms[:2], d.rms_m_s2(), rtol=0.25)
    assert rms[:2].min() > 5 * collect_cmd.TORQUE.rms_m_s2()  # ~5x the estimate errors' share, not the ideal stub's
    # the down axis keeps the ideal stub's size: its thrust changes modulate the horizontal response
    np.testing.assert_allclose(rms[2], collect_cmd.TORQUE.rms_m_s2(), rtol=0.25)
    assert rms[2] / 9.80665 < 0.01  # < 1 % of the hover thrust
    for axis in range(3):  # the power sits above the spiral's rate and below the attitude loop's bandwidth
        assert power_band(u[:, axis], 0.01, 2 * SPIRAL_RATE_RAD_S, PX4_ATTITUDE_WN_RAD_S / 1.5) > 0.97
    # the tilt the exploration alone asks for stays inside the companion's 35 deg default (PX4: 45 deg)
    tilt_deg = np.degrees(np.arctan(np.hypot(u[:, 0], u[:, 1]) / 9.81))
    assert tilt_deg.max() < 30.0 and np.sqrt(np.mean(tilt_deg**2)) < 7.0


def test_torque_default_and_the_demo_keep_the_ideal_stub_values():
    e = exploration("--inner", "torque")
    d = collect_cmd.TORQUE
    assert (e.position.amplitude, e.position.count, e.position.band_rad_s) == (0.02, 20, (0.5, 10.0))
    assert e.attitude is not None and e.attitude.amplitude == d.att_amp == collect_cmd.EXPLORE_ATT_AMP
    assert (collect_cmd.EXPLORE_POS_AMP_M_S2, collect_cmd.EXPLORE_COUNT) == (d.pos_amp_m_s2, d.count)


@pytest.mark.parametrize("inner", ["autopilot", "torque"])
def test_flags_override_the_defaults_of_either_inner_mode(inner):
    e = exploration("--inner", inner, "--explore-pos-amp-m-s2", "0.35", "--explore-count", "8",
                    "--explore-band-rad-s", "2,3", "--seed", "4")
    assert (e.position.amplitude, e.position.count, e.position.band_rad_s, e.position.seed) == (0.35, 8, (2.0, 3.0), 4)
    down = exploration("--inner", inner, "--explore-pos-amp-m-s2", "0.1", "--explore-down-amp-m-s2", "0.05").position
    np.testing.assert_array_equal(down.amplitudes, (0.1, 0.1, 0.05))
    assert np.all((e.position.omega_rad_s >= 2.0) & (e.position.omega_rad_s <= 3.0))
    assert exploration("--inner", inner, "--explore-pos-amp-m-s2", "0").position is None

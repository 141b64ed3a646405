"""Zero-phase low-pass smoothing: removes white noise, keeps an in-band sinusoid without delay."""

import numpy as np
import pytest

from ddpi_mav.learn.smoothing import lowpass_zero_phase

FS_HZ = 250.0


def _sine(n=2500, f_hz=1.0, noise=0.0, seed=0):
    t = np.arange(n) / FS_HZ
    clean = np.stack([np.sin(2 * np.pi * f_hz * t), 0.5 * np.cos(2 * np.pi * f_hz * t)], -1)
    return t, clean, clean + np.random.default_rng(seed).normal(0.0, noise, clean.shape)


def test_removes_white_noise_and_keeps_the_sinusoid():
    t, clean, noisy = _sine(noise=0.05)
    out = lowpass_zero_phase(t, noisy, 5.0)
    inner = slice(250, -250)  # away from the edges
    err_before = np.sqrt(np.mean((noisy - clean)[inner] ** 2))
    err_after = np.sqrt(np.mean((out - clean)[inner] ** 2))
    # white noise power left below 5 Hz of 125 Hz: 4 %, i.e. about 0.2 of the RMS
    assert err_after < 0.3 * err_before
    assert err_after < 0.015


def test_in_band_signal_unchanged_and_not_delayed():
    t, clean, _ = _sine(f_hz=1.6)  # 10 rad/s, the top of the exploration band
    out = lowpass_zero_phase(t, clean, 5.0)
    inner = slice(250, -250)
    assert np.max(np.abs(out - clean)[inner]) < 2e-3
    lag = np.argmax(np.correlate(out[inner, 0], clean[inner, 0], "full")) - (len(clean[inner]) - 1)
    assert lag == 0


def test_off_and_above_nyquist_return_the_input():
    t, _, noisy = _sine(noise=0.05)
    np.testing.assert_array_equal(lowpass_zero_phase(t, noisy, 0.0), noisy)
    np.testing.assert_array_equal(lowpass_zero_phase(t, noisy, FS_HZ), noisy)


def test_one_dimensional_input_keeps_its_shape():
    t, _, noisy = _sine(noise=0.05)
    assert lowpass_zero_phase(t, noisy[:, 0], 5.0).shape == (len(t),)


@pytest.mark.parametrize("jitter", [0.0, 0.1])
def test_constant_and_ramp_pass_through(jitter):
    rng = np.random.default_rng(1)
    t = np.cumsum(np.full(1000, 1 / FS_HZ) * (1 + jitter * rng.uniform(-1, 1, 1000)))
    y = 3.0 + 2.0 * t
    np.testing.assert_allclose(lowpass_zero_phase(t, y, 5.0), y, atol=1e-4 if jitter == 0 else 2e-2)

"""First-stage regressors of the exogenous instruments (ddpi_mav.training.autopilot_loop.instruments) on high-passed data."""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from ddpi_mav.training.autopilot_loop import consistency, instruments

H = 0.008
T = np.arange(0.0, 60.0, H)


def _exploration(seed: int = 0) -> np.ndarray:
    """Two axes of 20 sines at 1-7 rad/s (collect --inner autopilot's default band), (N, 2)."""
    rng = np.random.default_rng(seed)
    w, phase = rng.uniform(1.0, 7.0, (2, 20)), rng.uniform(0, 2 * np.pi, (2, 20))
    return np.stack([np.sin(T[:, None] * w[i] + phase[i]).sum(axis=1) for i in range(2)], axis=1) * 0.16


def _r2(F: np.ndarray, y: np.ndarray) -> float:
    fit = F @ np.linalg.lstsq(F, y, rcond=None)[0]
    return 1.0 - float(np.sum((y - fit) ** 2) / np.sum((y - y.mean()) ** 2))


def test_without_highpass_the_regressors_are_the_plain_bank_at_the_kept_samples():
    ex = _exploration()
    kept = T[100:-100]
    np.testing.assert_array_equal(instruments.highpassed_regressors(T, ex, 0.04, 0.0, kept),
                                  instruments.regressors(T, ex, 0.04)[100:-100])


def test_highpassed_bank_relates_highpassed_data_to_the_exploration():
    """A state that responds to the exploration through a 1.5 s lag (slower than the former bank's 0.2 s), high-passed
    at 1 rad/s and edge-trimmed as the trainer does: the bank filtered alike explains it (R^2 > 0.999), and its
    columns carry no constant (the high-pass removed it; the constant column is kept)."""
    ex = _exploration() + 0.05  # an offset in the logged exploration
    alpha = 1.0 - np.exp(-H / 1.5)
    response = lfilter([alpha], [1.0, alpha - 1.0], ex[:, 0])
    keep = consistency.edge_trim(T, 1.0)
    y = consistency.highpass_zero_phase(T, response, 1.0)[keep]
    bank = instruments.highpassed_regressors(T, ex, 0.04, 1.0, T[keep])
    assert _r2(bank, y) > 0.999
    assert np.all(bank[:, 0] == 1.0) and np.abs(bank[:, 1:].mean(axis=0)).max() < 0.01

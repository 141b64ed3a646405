"""Zero-phase low-pass smoothing of logged signals before the moments are computed (pure).

Measurement noise makes the Bellman equation an errors-in-variables problem (ALGORITHM §2):
white noise on the states dominates ``phi(t_k) - phi(t_{k-1})`` over short windows and biases
the quadratic moments. A zero-phase Butterworth low-pass (forward-backward, no delay) at a
cutoff well above the closed-loop and exploration band removes most of that noise and leaves
the in-band signal unchanged. It is a filter, not a plant model: the trainer stays model-free.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, sosfiltfilt

FloatArray = NDArray[np.float64]
#: Butterworth order (the forward-backward pass doubles it: 8th-order magnitude, zero phase)
ORDER = 4


def lowpass_zero_phase(t_s: ArrayLike, y: ArrayLike, cutoff_hz: float, order: int = ORDER) -> FloatArray:
    """``y`` (N,) or (N, d) sampled at ``t_s`` (N,) s, low-passed at ``cutoff_hz`` with zero phase.

    The filter is designed for the median sample interval (telemetry jitter is small against
    the cutoff). ``cutoff_hz <= 0`` returns a copy; a cutoff at or above the Nyquist frequency,
    or a segment too short to pad, is returned unchanged as well.
    """
    y = np.array(y, dtype=float)
    t = np.asarray(t_s, float)
    if cutoff_hz <= 0 or len(t) < 2:
        return y
    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff_hz >= 0.5 * fs:
        return y
    sos = butter(order, cutoff_hz, btype="low", fs=fs, output="sos")
    pad = 3 * (2 * len(sos) + 1)
    if y.shape[0] <= pad:
        return y
    return sosfiltfilt(sos, y, axis=0, padtype="odd", padlen=min(y.shape[0] - 1, max(pad, int(fs / cutoff_hz) * 3)))

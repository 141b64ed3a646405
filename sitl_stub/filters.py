"""Discrete filters PX4 uses on its sensor paths (pure, plain floats)."""

from __future__ import annotations

import math


class LowPass2p:
    """PX4 ``math::LowPassFilter2p``: second-order Butterworth low-pass (direct form II), one per channel."""

    def __init__(self, sample_hz: float, cutoff_hz: float, channels: int = 3) -> None:
        self.n = channels
        self._d1 = [0.0] * channels
        self._d2 = [0.0] * channels
        self.passthrough = not (0.0 < cutoff_hz < sample_hz / 2)
        if self.passthrough:
            return
        ohm = math.tan(math.pi * cutoff_hz / sample_hz)
        c = 1.0 + 2.0 * math.cos(math.pi / 4) * ohm + ohm * ohm
        self.b0 = ohm * ohm / c
        self.a1 = 2.0 * (ohm * ohm - 1.0) / c
        self.a2 = (1.0 - 2.0 * math.cos(math.pi / 4) * ohm + ohm * ohm) / c

    def reset(self, value: tuple[float, ...]) -> None:
        """Settle the filter on a constant input ``value``."""
        if self.passthrough:
            return
        gain = 1.0 / (1.0 + self.a1 + self.a2)  # state of a settled filter
        self._d1 = [v * gain for v in value]
        self._d2 = list(self._d1)

    def apply(self, sample: tuple[float, ...]) -> tuple[float, ...]:
        if self.passthrough:
            return sample
        out = []
        d1, d2, b0, a1, a2 = self._d1, self._d2, self.b0, self.a1, self.a2
        for i in range(self.n):
            d0 = sample[i] - d1[i] * a1 - d2[i] * a2
            out.append(b0 * (d0 + 2.0 * d1[i] + d2[i]))
            d2[i] = d1[i]
            d1[i] = d0
        return tuple(out)


class LowPass1p:
    """First-order low-pass (PX4 ``AlphaFilter`` with alpha = dt / (dt + 1 / (2 pi fc)))."""

    def __init__(self, sample_hz: float, cutoff_hz: float, channels: int = 3) -> None:
        dt = 1.0 / sample_hz
        self.alpha = dt / (dt + 1.0 / (2.0 * math.pi * cutoff_hz)) if cutoff_hz > 0 else 1.0
        self.state = [0.0] * channels

    def apply(self, sample: tuple[float, ...]) -> tuple[float, ...]:
        a, s = self.alpha, self.state
        for i in range(len(s)):
            s[i] += a * (sample[i] - s[i])
        return tuple(s)

"""The motion-tracking filters of the paper: moving average, then first-order low-pass.

Both run sample by sample at Δt_con and hold their state, so the same filter object gives
the same output in the node and in the engine.
"""
from __future__ import annotations

import math

import numpy as np


class MovingAverage:
    """Mean of the last `window` samples of a vector signal (fewer at the start)."""

    def __init__(self, window: int, size: int):
        if window < 1:
            raise ValueError(f'moving-average window must be >= 1, got {window}')
        self.window = window
        self._samples = np.zeros((window, size))
        self._count = 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self._samples[self._count % self.window] = x
        self._count += 1
        n = min(self._count, self.window)
        return self._samples[:n].sum(axis=0) / n


class LowPass:
    """First-order low-pass y' = (x − y)/τ, τ = 1/(2π f_c), discretised exactly for a
    sample held over dt [s]: y_k = y_{k−1} + α (x_k − y_{k−1}), α = 1 − exp(−dt/τ)."""

    def __init__(self, cutoff_hz: float, dt: float, initial: np.ndarray):
        if cutoff_hz <= 0 or dt <= 0:
            raise ValueError('low-pass cutoff and dt must be > 0')
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)
        self.y = np.array(initial, dtype=float)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.y = self.y + self.alpha * (np.asarray(x, dtype=float) - self.y)
        return self.y.copy()


class TrackingFilter:
    """Moving average followed by low-pass, as applied to the measured body motion."""

    def __init__(self, window: int, cutoff_hz: float, dt: float, initial: np.ndarray):
        self.average = MovingAverage(window, len(initial))
        self.lowpass = LowPass(cutoff_hz, dt, initial)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.lowpass(self.average(x))

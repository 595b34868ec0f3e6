"""The motion-tracking filters of the paper: moving average, then first-order low-pass.

Both run sample by sample at Δt_con and hold their state, so the same filter object gives
the same output in the node and in the engine.  The per-sample work is compiled (numba).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def moving_average(x, ring, count):
    """Store sample number `count` in the ring of the last len(ring) samples; their mean
    (of fewer at the start)."""
    ring[count % ring.shape[0]] = x
    n = min(count + 1, ring.shape[0])
    return ring[:n].sum(axis=0) / n


@njit(cache=True)
def track(x, ring, count, y, alpha):
    """Moving average of the last len(ring) samples, then y += α (average − y); y in place."""
    average = moving_average(x, ring, count)
    y += alpha * (average - y)
    return y.copy()


def lowpass_gain(cutoff_hz: float, dt: float) -> float:
    """α of the first-order low-pass y' = (x − y)/τ, τ = 1/(2π f_c), discretised exactly for
    a sample held over dt [s]: y_k = y_{k−1} + α (x_k − y_{k−1}), α = 1 − exp(−dt/τ)."""
    if cutoff_hz <= 0 or dt <= 0:
        raise ValueError('low-pass cutoff and dt must be > 0')
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt)


class TrackingFilter:
    """Moving average (window samples) followed by the low-pass (cutoff [Hz] at dt [s])."""

    def __init__(self, window: int, cutoff_hz: float, dt: float, initial: np.ndarray):
        if window < 1:
            raise ValueError(f'moving-average window must be >= 1, got {window}')
        # the filter's state, public so that a compiled caller can run `track` on it
        self.alpha = lowpass_gain(cutoff_hz, dt)
        self.ring = np.zeros((window, len(initial)))   # the last `window` samples
        self.count = 0                                  # samples seen
        self.y = np.array(initial, dtype=float)         # low-pass output

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = track(np.asarray(x, dtype=float), self.ring, self.count, self.y, self.alpha)
        self.count += 1
        return out

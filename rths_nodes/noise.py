"""Sensor noise drawn a block at a time.

The body's motion tracker takes 12 standard normals per control step, the load cell one per
controller substep (scaled to its σ [N] as the block is drawn).  A numpy Generator's
normals come from its bit stream in order, so the k-th row of a block is exactly what the
k-th call of `rng.standard_normal(width)` would have returned (test_noise.py): a block only
saves the call, about 0.6 µs per step each.
"""
from __future__ import annotations

import numpy as np

ROWS = 1024          # control steps drawn at once (2 s of lab time at 2 ms)


class NormalRows:
    """Rows of `width` normals from `rng`, `rows` of them drawn at a time: standard normals
    times `scale` (their standard deviation, in the caller's unit), multiplied a block at a
    time, the very products of a row times `scale` (about 0.6 µs per row saved)."""

    def __init__(self, rng: np.random.Generator, width: int, rows: int = ROWS,
                 scale: float = 1.0):
        self.rng = rng
        self.width = width
        self.rows = rows
        self.scale = scale
        self._block = np.empty((0, width))
        self._next = 0

    def _draw(self) -> None:
        self._block = self.rng.standard_normal((self.rows, self.width))
        self._block *= self.scale
        self._next = 0

    def next(self) -> np.ndarray:
        """The next row (width,), a view into the block: read it, do not keep it."""
        if self._next == self._block.shape[0]:
            self._draw()
        row = self._block[self._next]
        self._next += 1
        return row

    def take(self, n: int) -> np.ndarray:
        """The next n rows (n, width), exactly what n calls of `next` would have returned
        (a copy: kept rows stay valid)."""
        out = np.empty((n, self.width))
        done = 0
        while done < n:
            if self._next == self._block.shape[0]:
                self._draw()
            count = min(n - done, self._block.shape[0] - self._next)
            out[done:done + count] = self._block[self._next:self._next + count]
            self._next += count
            done += count
        return out

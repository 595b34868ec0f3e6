"""Matrix-vector products for the per-step kernels, written as loops.

Inside numba, `a @ x` calls BLAS: about 0.2 µs per 6×6 product, most of it the call, and
the order of the sums is whatever the machine's BLAS kernel chooses (FMA or not, unrolled
or not).  The loop costs a few ns and sums in index order on every machine, which is what
the determinism contract wants of a kernel that runs 500 times per second of lab time.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline='always')
def matvec(a, x):
    """a @ x for a (n, m) matrix and an (m,) vector, summed over m in index order."""
    n, m = a.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += a[i, j] * x[j]
        out[i] = s
    return out

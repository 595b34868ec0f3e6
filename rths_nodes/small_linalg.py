"""Matrix-vector products for the per-step kernels, written as loops.

Inside numba, `a @ x` calls BLAS: about 0.2 µs per 6×6 product, most of it the call, and
the order of the sums is whatever the machine's BLAS kernel chooses (FMA or not, unrolled
or not).  The loop costs a few ns and sums in index order on every machine, which is what
the determinism contract wants of a kernel that runs 500 times per second of lab time.

The fits (`rths diagnose`, `rths sysid fit`) run with BLAS on one thread (`one_blas_thread`)
and take their covariances from `gram_inverse`.
"""
from __future__ import annotations

import functools

import numpy as np
from numba import njit


def gram_inverse(jac: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ (a pseudo-inverse where singular) of a Jacobian `jac`, computed with its
    columns scaled to unit norm and scaled back.  Columns of a fit's Jacobian differ by five
    orders of magnitude and more (the cable stiffness against the motor stiffness, whose
    r·k_motor is 2·10⁻⁵ of the drum's stiffness): the pseudo-inverse of the unscaled JᵀJ
    cuts its smallest singular values at a tolerance relative to the largest and gave the
    motor stiffness a relative standard error of 2·10⁻⁹ where its own column allows no
    better than 0.14 (scaled: 343, undetermined)."""
    norms = np.linalg.norm(jac, axis=0)
    d = 1.0 / np.where(norms > 0, norms, 1.0)      # a zero column stays zero
    scaled = jac * d
    return d[:, None] * np.linalg.pinv(scaled.T @ scaled) * d[None, :]


def one_blas_thread(function):
    """`function` run with BLAS (OpenBLAS, as numpy and scipy bundle it) on one thread.  The
    fits' matrices are small (Jacobians of a few columns): a second BLAS thread buys nothing
    there and spins against the fits' own threads (one diagnosis: 117 s with two BLAS
    threads, 89 s with one), and BLAS sums in an order that depends on its thread count,
    which is the machine's core count unless limited: with one thread the report no longer
    depends on how many cores ran it."""
    @functools.wraps(function)
    def limited(*args, **kwargs):
        from threadpoolctl import threadpool_limits
        with threadpool_limits(limits=1, user_api='blas'):
            return function(*args, **kwargs)
    return limited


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

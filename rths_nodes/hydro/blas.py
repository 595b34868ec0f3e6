"""OpenBLAS on one thread for a while: the radiation fit's small SVDs and matrix logarithms.

On these 2-core machines under load, OpenBLAS's worker threads make a 100×100 SVD take
~0.4 s instead of ~2 ms (measured), so fitting the radiation state space took 9-12 s at a
node's start instead of under one.  One thread is also deterministic (the same sums in the
same order in every process), which the bit-identity between layouts relies on.  numpy and
scipy each load their own OpenBLAS; both are limited, then restored.
"""
from __future__ import annotations

import contextlib
import ctypes

_NAMES = (('scipy_openblas_set_num_threads64_', 'scipy_openblas_get_num_threads64_'),
          ('scipy_openblas_set_num_threads', 'scipy_openblas_get_num_threads'),
          ('openblas_set_num_threads', 'openblas_get_num_threads'))


def _libraries():
    found = []
    try:
        with open('/proc/self/maps') as maps:
            paths = sorted({line.split()[-1] for line in maps if 'openblas' in line.lower()
                            and line.split()[-1].startswith('/')})
    except OSError:
        return found
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for set_name, get_name in _NAMES:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                found.append((getattr(lib, set_name), getattr(lib, get_name)))
                break
    return found


@contextlib.contextmanager
def single_threaded():
    """Run the body of the with-statement with every loaded OpenBLAS on one thread."""
    import numpy  # noqa: F401  (load numpy's and scipy's libraries before looking)
    import scipy.linalg  # noqa: F401
    libs = _libraries()
    saved = [get() for _, get in libs]
    for set_threads, _ in libs:
        set_threads(1)
    try:
        yield
    finally:
        for (set_threads, _), n in zip(libs, saved):
            set_threads(n)

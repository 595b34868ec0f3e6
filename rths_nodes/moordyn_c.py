"""MoorDyn's C API called from compiled code, so that the engine's loop need not return to
Python at every host exchange.

The `moordyn` wheel's extension (cmoordyn) hands the system to Python as a capsule and each
`moordyn.Step` converts lists to C arrays and back; with the sample and the answer around it
an exchange cost ~20 µs of Python besides MoorDyn's own step (measured when the engine still
returned to Python at each exchange).  Here the same `MoorDyn_Step` of the same loaded
library is called with the same doubles, so its answers are the wrapper's bit for bit
(test_engine_loop.py); the function and the system are passed to the compiled code as
addresses (integers), so that the compiled code holds no process-specific constant and
numba's cache stays valid.

Also a monotonic clock (clock_gettime) for timing MoorDyn inside the loop.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import functools
import glob
from pathlib import Path

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

CLOCK_MONOTONIC = 1             # Linux's clockid for clock_gettime


def _library() -> ctypes.CDLL | None:
    """The libmoordyn the `moordyn` module loaded (the wheel's own copy), or else one on the
    system's library path (ctypes.util.find_library runs ldconfig/gcc: asked only then);
    None if neither is found."""
    try:
        import moordyn
    except ImportError:
        return None
    here = Path(moordyn.__file__).resolve().parent.parent
    for path in sorted(glob.glob(str(here / 'moordyn.libs' / 'libmoordyn*'))):
        try:
            return ctypes.CDLL(path)
        except OSError:
            continue
    found = ctypes.util.find_library('moordyn')
    try:
        return ctypes.CDLL(found) if found else None
    except OSError:
        return None


@functools.lru_cache(maxsize=None)
def step_address() -> int | None:
    """The address of MoorDyn_Step, or None when the library cannot be found (the engine
    then steps through the Python wrapper)."""
    library = _library()
    if library is None or not hasattr(library, 'MoorDyn_Step'):
        return None
    return ctypes.cast(library.MoorDyn_Step, ctypes.c_void_p).value


def system_address(capsule) -> int:
    """The MoorDyn system a `moordyn.Create` capsule holds, as an address."""
    get = ctypes.pythonapi.PyCapsule_GetPointer
    get.restype = ctypes.c_void_p
    get.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return get(capsule, b'MoorDyn')


@functools.lru_cache(maxsize=None)
def clock_address() -> int:
    """The address of libc's clock_gettime (the process's own symbols hold libc)."""
    return ctypes.cast(ctypes.CDLL(None).clock_gettime, ctypes.c_void_p).value


@intrinsic
def _call6(typingctx, address, a, b, c, d, e, f):
    """int (*)(void*, void*, void*, void*, void*, void*) at `address`, called with six
    addresses."""
    signature = types.int32(types.uintp, types.uintp, types.uintp, types.uintp, types.uintp,
                            types.uintp, types.uintp)

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        function = ir.FunctionType(ir.IntType(32), [pointer] * 6)
        target = builder.inttoptr(args[0], function.as_pointer())
        return builder.call(target, [builder.inttoptr(x, pointer) for x in args[1:]])
    return signature, codegen


@intrinsic
def _call2(typingctx, address, a, b):
    """int (*)(long, void*) at `address`."""
    signature = types.int32(types.uintp, types.intp, types.uintp)

    def codegen(context, builder, sig, args):
        pointer = ir.IntType(8).as_pointer()
        function = ir.FunctionType(ir.IntType(32), [ir.IntType(64), pointer])
        target = builder.inttoptr(args[0], function.as_pointer())
        return builder.call(target, [args[1], builder.inttoptr(args[2], pointer)])
    return signature, codegen


@njit(cache=True)
def moordyn_step(address, system, x, v, force, t, dt):
    """MoorDyn_Step(system, x, v, force, &t, &dt): x, v (3,) the coupled point's position
    [m] and velocity [m/s], force (3,) written [N]; t, dt (1,) [s] (MoorDyn may change
    them).  Returns MoorDyn's error code (0: success)."""
    return _call6(address, system, x.ctypes.data, v.ctypes.data, force.ctypes.data,
                  t.ctypes.data, dt.ctypes.data)


@njit(cache=True)
def monotonic_ns(address, timespec):
    """clock_gettime(CLOCK_MONOTONIC) [ns]; timespec: an int64 (2,) scratch array."""
    _call2(address, CLOCK_MONOTONIC, timespec.ctypes.data)
    return timespec[0] * 1_000_000_000 + timespec[1]


def new_timespec() -> np.ndarray:
    return np.zeros(2, dtype=np.int64)

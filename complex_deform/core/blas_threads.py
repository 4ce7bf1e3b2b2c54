"""Run a frame's matrix products on one thread, and a bind's two threads of work on one BLAS thread each.

A frame multiplies a matrix of a few hundred kilobytes to a few tens of
megabytes by one vector: memory-bound work that a second BLAS thread speeds
up little, while handing it to a BLAS worker thread costs a scheduler wake-up
whenever the cores are busy (Blender's own threads, a render, other
programs): measured at 10-40 ms per product instead of 0.01 ms on a loaded
machine.  So the handler limits NumPy's OpenBLAS (the BLAS of NumPy's wheels,
which Blender bundles) to one thread while it runs and restores the previous
count after.  A bind that runs two pieces of work on two threads of its own
(P2P Rigid's) does the same: each of them with BLAS threads of its own would
put four threads on two cores (measured: 0.65-0.70 s instead of 0.44 s).
Where no OpenBLAS is found this does nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
from contextlib import contextmanager

# Symbol prefixes of the OpenBLAS builds NumPy wheels ship (64-bit integer interfaces first).
_PREFIXES = ("scipy_openblas", "openblas")
_SUFFIXES = ("64_", "_64", "")

_functions: tuple | None = None  # (get, set), or () where none was found


def _find() -> tuple:
    import numpy

    root = os.path.dirname(numpy.__file__)
    patterns = [os.path.join(root, "..", "numpy.libs", "*openblas*"), os.path.join(root, ".dylibs", "*openblas*"),
                os.path.join(root, "..", "scipy_openblas64", "lib", "*openblas*")]
    for path in (p for pattern in patterns for p in sorted(glob.glob(pattern))):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in _PREFIXES:
            for suffix in _SUFFIXES:
                get = getattr(library, f"{prefix}_get_num_threads{suffix}", None)
                put = getattr(library, f"{prefix}_set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    get.restype, put.argtypes = ctypes.c_int, [ctypes.c_int]
                    return get, put
    return ()


@contextmanager
def single_threaded():
    """NumPy's BLAS on one thread inside the block."""
    global _functions
    if _functions is None:
        try:
            _functions = _find()
        except Exception:  # noqa: BLE001 - an unusual NumPy build: leave its threads alone
            _functions = ()
    if not _functions:
        yield
        return
    get, put = _functions
    previous = get()
    if previous > 1:
        put(1)
    try:
        yield
    finally:
        if previous > 1:
            put(previous)

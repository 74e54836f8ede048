"""Keeping numpy's OpenBLAS on one thread while the bake's own threads run. No bpy use.

The bake runs one worker thread per core, and each calls small BLAS products
between its Embree calls. OpenBLAS would start its own threads for those and spin
them while they wait, taking cycles from the other worker's Embree traversal: on
the project's 2-core machine that alone cost 15% of the bake's speed
(benchmarks/bench_bake_vs_embree.py: ratio 0.78 with OpenBLAS threads, 0.90
without). This finds the OpenBLAS that numpy loaded (the way threadpoolctl does,
through the library's own openblas_set_num_threads) and sets one thread for the
duration; where there is none (another BLAS), it does nothing.
"""

import contextlib
import ctypes
import glob
import os
import threading

import numpy as np

_SUFFIXES = ("", "64_", "_64")
_lock = threading.Lock()
_cached = []


def _openblas_functions():
    """(get, set) ctypes functions of numpy's OpenBLAS, or None."""
    if _cached:
        return _cached[0]
    found = None
    folder = os.path.dirname(np.__file__)
    candidates = glob.glob(os.path.join(folder + ".libs", "*openblas*")) + \
        glob.glob(os.path.join(folder, ".dylibs", "*openblas*")) + \
        glob.glob(os.path.join(folder, "core", "*openblas*"))
    for path in candidates:
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for suffix in _SUFFIXES:
            getter = getattr(library, "openblas_get_num_threads" + suffix, None)
            setter = getattr(library, "openblas_set_num_threads" + suffix, None)
            if getter is not None and setter is not None:
                getter.restype = ctypes.c_int
                setter.argtypes = [ctypes.c_int]
                found = (getter, setter)
                break
        if found:
            break
    _cached.append(found)
    return found


@contextlib.contextmanager
def single_threaded_blas(enabled=True):
    """Within the block, numpy's OpenBLAS uses one thread (restored afterwards)."""
    functions = _openblas_functions() if enabled else None
    if functions is None:
        yield
        return
    get, set_ = functions
    with _lock:
        before = get()
        set_(1)
    try:
        yield
    finally:
        with _lock:
            set_(before)

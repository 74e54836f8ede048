"""Keeping the bake's memory off Linux's transparent huge pages while it runs. No bpy use.

numpy asks the kernel for transparent huge pages (madvise MADV_HUGEPAGE) on every
array of 4 MB or more, and Embree on every block of its ray structure. Where the
kernel's huge-page "defrag" setting is ``madvise`` (a common default, and this
project's machine), each first touch of such memory then waits while the kernel
compacts memory to find a free 2 MB page. A bake makes hundreds of fresh arrays of
that size (a million-triangle mesh's positions, normals, areas, sample points) and
Embree's BVH, so the first bake of the million-triangle benchmark in a process spent
6.95 s in the kernel (1.08 s without numpy's requests), and building its Embree scene
took 1.04 s of which 0.9 s in the kernel (0.19 s without huge pages), while tracing
ran at the same rate either way (the memory is streamed, so huge pages' smaller TLB
cost buys nothing back). Figures and commands: docs/NOTES-bake.md, "The first bake
in a process". The values computed are the same bits either way.

Within :func:`without_huge_pages` two process-wide switches are off: numpy's own
(``_set_madvise_hugepage``, the switch behind its ``NUMPY_MADVISE_HUGEPAGE``
environment variable) and, on Linux, the process's transparent huge pages
(``prctl(PR_SET_THP_DISABLE)``, which also covers Embree's requests). The values
found on entry are put back when the last of any overlapping bakes leaves (a modal
bake's phases run in two threads). Where a switch does not exist (another platform,
another numpy), it is left alone.
"""

import contextlib
import ctypes
import functools
import sys
import threading

import numpy as np

#: prctl(2) options (linux/prctl.h).
PR_SET_THP_DISABLE = 41
PR_GET_THP_DISABLE = 42

_lock = threading.Lock()
_depth = 0
_before = None
_libc = []


def _numpy_switch():
    """numpy's ``_set_madvise_hugepage(bool) -> previous bool``, or None where there is none."""
    for module_name in ("_core", "core"):
        module = getattr(np, module_name, None)
        multiarray = getattr(module, "multiarray", None) if module is not None else None
        function = getattr(multiarray, "_set_madvise_hugepage", None)
        if function is not None:
            return function
    return None


def _prctl():
    """libc's prctl where the process's huge pages can be switched off (Linux), else None."""
    if not _libc:
        found = None
        if sys.platform.startswith("linux"):
            try:
                prctl = ctypes.CDLL(None).prctl
                prctl.restype = ctypes.c_int
                if prctl(PR_GET_THP_DISABLE, 0, 0, 0, 0) >= 0:
                    found = prctl
            except (OSError, AttributeError):
                found = None
        _libc.append(found)
    return _libc[0]


def _state():
    """(numpy asks for huge pages, the process's huge pages are on): None where a switch is missing."""
    numpy_switch, prctl = _numpy_switch(), _prctl()
    numpy_on = None
    if numpy_switch is not None:
        numpy_on = bool(numpy_switch(False))
        numpy_switch(numpy_on)
    process_on = None if prctl is None else prctl(PR_GET_THP_DISABLE, 0, 0, 0, 0) == 0
    return numpy_on, process_on


def _set(state):
    numpy_on, process_on = state
    if numpy_on is not None:
        _numpy_switch()(numpy_on)
    if process_on is not None:
        _prctl()(PR_SET_THP_DISABLE, 0 if process_on else 1, 0, 0, 0)


def huge_pages_requested():
    """(numpy asks for huge pages, the process may get them) now; None for a switch this platform lacks."""
    with _lock:
        return _state()


@contextlib.contextmanager
def without_huge_pages():
    """Within the block neither numpy nor the process asks for transparent huge pages (restored afterwards)."""
    global _depth, _before
    with _lock:
        if _depth == 0:
            _before = _state()
            _set(tuple(None if on is None else False for on in _before))
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                _set(_before)


def without_huge_pages_during(method):
    """Decorator: the method runs within :func:`without_huge_pages`."""
    @functools.wraps(method)
    def wrapped(*args, **kwargs):
        with without_huge_pages():
            return method(*args, **kwargs)
    return wrapped

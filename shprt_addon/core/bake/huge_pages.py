"""Keeping numpy from asking Linux for huge pages while a bake runs. No bpy use.

numpy asks the kernel for transparent huge pages (madvise MADV_HUGEPAGE) on every
array of 4 MB or more. Where the kernel's huge-page "defrag" setting is ``madvise``
(a common default, and this project's machine), each first touch of such an array
then waits while the kernel compacts memory to find a free 2 MB page. A bake makes
hundreds of fresh arrays of that size (a million-triangle mesh's positions,
normals, areas, sample points, ray blocks), so its first run in a process spent
6.95 s in the kernel against 1.08 s without the request, and the whole
million-triangle benchmark took 19.9 s against 15.9 s (docs/NOTES-bake.md, "The
first bake in a process"); the values computed are the same bits either way. The
arrays are streamed once, so huge pages' smaller TLB cost buys nothing back.

numpy keeps the choice in one process-wide switch (``_set_madvise_hugepage``, the
switch behind its ``NUMPY_MADVISE_HUGEPAGE`` environment variable). Within
:func:`without_huge_pages` it is off, and the value found on entry is put back when
the last of any overlapping bakes leaves (a modal bake's phases run in two threads).
Where numpy has no such switch (another platform, another version), nothing changes.
"""

import contextlib
import functools
import threading

import numpy as np

_lock = threading.Lock()
_depth = 0
_before = None


def _switch():
    """numpy's ``_set_madvise_hugepage(bool) -> previous bool``, or None where there is none."""
    for module_name in ("_core", "core"):
        module = getattr(np, module_name, None)
        multiarray = getattr(module, "multiarray", None) if module is not None else None
        function = getattr(multiarray, "_set_madvise_hugepage", None)
        if function is not None:
            return function
    return None


def huge_pages_requested():
    """True if numpy asks for huge pages now (reads the switch by setting it back at once)."""
    switch = _switch()
    if switch is None:
        return False
    with _lock:
        now = bool(switch(False))
        switch(now)
    return now


@contextlib.contextmanager
def without_huge_pages():
    """Within the block numpy does not ask for transparent huge pages (restored afterwards)."""
    global _depth, _before
    switch = _switch()
    if switch is None:
        yield
        return
    with _lock:
        if _depth == 0:
            _before = bool(switch(False))
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0:
                switch(_before)


def without_huge_pages_during(method):
    """Decorator: the method runs within :func:`without_huge_pages`."""
    @functools.wraps(method)
    def wrapped(*args, **kwargs):
        with without_huge_pages():
            return method(*args, **kwargs)
    return wrapped

"""Holding back what Blender prints on stdout and stderr while one call runs.

A failing operator (the glTF exporter) prints its whole Python traceback through
Blender's report system ("Error: Python: Traceback ..." on stdout in background mode,
at the file-descriptor level) before the RuntimeError that carries the same text
reaches us. The command line says one line instead, so descriptors 1 and 2 are pointed
at temporary files for the call; what was printed is handed back, to be replayed when
the call succeeded (the exporter's log and warnings) and dropped when it failed.
"""

import contextlib
import os
import sys
import tempfile

HELD_DESCRIPTORS = (1, 2)


@contextlib.contextmanager
def held_output():
    """``with held_output() as held:`` ... ``held[1]``, ``held[2]``: the text printed to fd 1 and 2 inside.

    Only the descriptors move: ``sys.stdout`` and ``sys.stderr`` stay the same objects (in a
    command-line process they write to fds 1 and 2), so that a logging handler made inside
    (the exporter makes one on its first use) keeps a stream that outlives the call."""
    held = {fd: "" for fd in HELD_DESCRIPTORS}
    _flush_all()
    saved, sinks = {}, {}
    try:
        for fd in HELD_DESCRIPTORS:
            saved[fd] = os.dup(fd)
            sinks[fd] = tempfile.TemporaryFile(mode="w+b")
            os.dup2(sinks[fd].fileno(), fd)
    except OSError:                      # no such descriptor (an embedding host): hold what could be held
        pass
    try:
        yield held
    finally:
        _flush_all()
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        for fd, sink in sinks.items():
            sink.seek(0)
            held[fd] = sink.read().decode("utf-8", "replace")
            sink.close()


def replay(held):
    """Write held text back to stdout and stderr (a call that succeeded)."""
    if held.get(1):
        sys.stdout.write(held[1])
        sys.stdout.flush()
    if held.get(2):
        sys.stderr.write(held[2])
        sys.stderr.flush()


def _flush_all():
    """Python's and C's buffered streams, so that each write lands on the descriptor it was meant for."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass

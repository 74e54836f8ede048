"""Holding back what Blender's C code prints on stderr while one call runs.

A failing operator (the glTF exporter) prints its whole Python traceback through
Blender's report system, at the file-descriptor level, before the RuntimeError that
carries the same text reaches us. The command line says one line instead, so the
descriptor is pointed at a temporary file for the call; what was printed is handed
back, to be replayed when the call succeeded (the exporter's own warnings) and
dropped when it failed.
"""

import contextlib
import io
import os
import sys
import tempfile


@contextlib.contextmanager
def held_stderr():
    """``with held_stderr() as held:`` ... ``held[0]`` is the text printed to fd 2 inside."""
    held = [""]
    python_side = io.StringIO()        # Python's own sys.stderr may not be fd 2 (an embedding host, pytest)
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:                      # no descriptor 2: hold Python's side only
        with contextlib.redirect_stderr(python_side):
            try:
                yield held
            finally:
                held[0] = python_side.getvalue()
        return
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            with contextlib.redirect_stderr(python_side):
                yield held
        finally:
            _flush_c_streams()
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            held[0] = sink.read().decode("utf-8", "replace") + python_side.getvalue()


def _flush_c_streams():
    """fflush(NULL), so that C's buffered stderr lands in the sink before the descriptor moves back."""
    try:
        import ctypes
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass

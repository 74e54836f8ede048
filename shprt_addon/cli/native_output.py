"""What Blender prints on stdout and stderr: held back while one call runs, or kept out (--quiet).

A failing operator (the glTF exporter) prints its whole Python traceback through
Blender's report system ("Error: Python: Traceback ..." on stdout in background mode,
at the file-descriptor level) before the RuntimeError that carries the same text
reaches us. The command line says one line instead, so descriptors 1 and 2 are pointed
at temporary files for the call; what was printed is handed back, to be replayed when
the call succeeded (the exporter's log and warnings) and dropped when it failed.

``--quiet`` (QuietOutput) keeps standard output to shprt's own lines for the whole command.
Blender prints there as it works: its C code through the C library's stdout (``Read blend:``,
``Info: Saved copy as``, Cycles' render lines), the glTF exporter through Python (its ``INFO``
lines). While a quiet command runs, descriptor 1 points at the null device, and ``sys.stdout``
writes to the original standard output through a filter that passes only whole lines
beginning with ``shprt:``. Standard error (errors, notes, warnings) is left as it is.
"""

import contextlib
import io
import os
import sys
import tempfile

HELD_DESCRIPTORS = (1, 2)

#: The prefix of every line shprt itself prints to standard output (docs/INTERFACE.md).
OWN_LINE_PREFIX = "shprt:"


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


class OwnLinesOnly(io.TextIOBase):
    """A text stream that passes to ``stream`` only the whole lines that begin with OWN_LINE_PREFIX;
    after ``release(stream)``, everything, to that stream (a logging handler made during a quiet
    command may keep this object as its stream: in a Blender session it must go on working)."""

    def __init__(self, stream):
        super().__init__()
        self.stream, self.pending, self.filtering = stream, "", True

    def writable(self):
        return True

    def write(self, text):
        if not self.filtering:
            return self.stream.write(text)
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            if line.startswith(OWN_LINE_PREFIX):
                self.stream.write(line + "\n")
        return len(text)

    def flush(self):
        self.stream.flush()

    def release(self, stream):
        """Write a last unterminated line of shprt's (if it is one), then pass everything to ``stream``."""
        if self.pending.startswith(OWN_LINE_PREFIX):
            self.stream.write(self.pending)
        self.pending = ""
        self.stream.flush()
        self.stream, self.filtering = stream, False


class QuietOutput:
    """``with QuietOutput(quiet):`` standard output carries shprt's own lines only (module docstring);
    nothing changes without ``quiet``, or where standard output is not descriptor 1 (an embedding)."""

    def __init__(self, quiet):
        self.quiet = quiet
        self.saved_fd = self.saved_stdout = self.filtered = None

    def __enter__(self):
        try:
            on_descriptor_1 = self.quiet and sys.stdout.fileno() == 1
        except (AttributeError, OSError, ValueError):
            on_descriptor_1 = False
        if not on_descriptor_1:
            return self
        _flush_all()
        self.saved_fd = os.dup(1)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        os.close(null)
        self.saved_stdout = sys.stdout
        original = open(os.dup(self.saved_fd), "w", encoding=sys.stdout.encoding or "utf-8", errors="replace")
        self.filtered = OwnLinesOnly(original)
        sys.stdout = self.filtered
        return self

    def __exit__(self, *exc):
        if self.saved_fd is None:
            return False
        original = self.filtered.stream
        self.filtered.release(self.saved_stdout)
        original.close()
        sys.stdout = self.saved_stdout
        _flush_all()
        os.dup2(self.saved_fd, 1)
        os.close(self.saved_fd)
        self.saved_fd = None
        return False

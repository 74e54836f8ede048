"""Progress of a command on stderr.

On a terminal: one live line, rewritten in place while rays are traced (percent,
rays per second, time left). Elsewhere (a log, a pipe, CI): one line per stage
(reading, building the ray scene, tracing, compressing, writing), so that a log shows
where a long run is without filling up. Stage lines read ``shprt: progress: ...``
beside ``shprt: note:`` and ``shprt: error:``, so a script can tell them apart (a bad
input is still one ``shprt: error:`` line, after the stages that ran before it).
``--quiet`` prints neither.
"""

import sys
import time

STAGE_PREFIX = "shprt: progress: "
#: The live line is rewritten at most this often (seconds): faster only flickers.
LIVE_INTERVAL = 0.1


def format_duration(seconds):
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class Progress:
    """Stage lines and a live ray count; ``stream`` defaults to stderr."""

    def __init__(self, quiet=False, stream=None, live=None, clock=time.monotonic):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = quiet
        self.live = (hasattr(self.stream, "isatty") and self.stream.isatty()) if live is None else live
        self.clock = clock
        self._line_open = False
        self._last_draw = None
        self._start = None

    def stage(self, text):
        """A new stage: one line, ending any live line."""
        if self.quiet:
            return
        self._end_live_line()
        self.stream.write(f"{STAGE_PREFIX}{text}\n")
        self.stream.flush()

    def stage_times(self, stages):
        """One line with the seconds of a finished bake's stages ({stage: seconds}, the report's
        ``stages``), in milliseconds, so that a log shows where the bake's time went."""
        self.stage("took " + ", ".join(f"{name} {seconds * 1e3:.0f} ms" for name, seconds in stages.items()))

    def rays(self, points_done, points_total, rays_per_point):
        """The tracing callback: points done of total; on a terminal, redraws the live line."""
        if self.quiet or not self.live:
            return
        now = self.clock()
        if self._start is None or points_done == 0:
            self._start = now
        finished = points_done >= points_total
        if not finished and self._last_draw is not None and now - self._last_draw < LIVE_INTERVAL:
            return
        self._last_draw = now
        elapsed = now - self._start
        fraction = points_done / points_total if points_total else 1.0
        rate = points_done * rays_per_point / elapsed if elapsed > 0 else 0.0
        left = elapsed * (1 - fraction) / fraction if fraction > 0 else 0.0
        text = (f"{STAGE_PREFIX}tracing {100 * fraction:5.1f}%  {rate / 1e6:.2f} M rays/s  "
                f"{format_duration(left)} left")
        self.stream.write("\r" + text + "\x1b[K")       # carriage return, then clear to the line's end
        self.stream.flush()
        self._line_open = True
        if finished:
            self._end_live_line()

    def _end_live_line(self):
        if self._line_open:
            self.stream.write("\n")
            self.stream.flush()
            self._line_open = False
            self._last_draw = None

    def close(self):
        self._end_live_line()

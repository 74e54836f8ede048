"""An occluder that measures the time its callers spend inside the back end. No bpy use.

The bake traces and projects block by block in worker threads, interleaved, so the
wall time of the two cannot be taken apart with one clock. This wrapper adds up, per
calling thread, the seconds spent in ``occluded`` (Embree's share); the rest of those
threads' time is the bake's own work per ray and per point (bake_job.py splits the
wall time by that share).
"""

import threading
import time

from .occluder import SceneOccluder


class TimedOccluder(SceneOccluder):
    """Wraps an occluder (its frame and name too); :class:`occluder.Occluder`'s interface.

    seconds : float, the summed duration of every ``occluded`` call so far, over all threads.
    threads : set of the thread idents that called it.
    """

    def __init__(self, occluder):
        super().__init__(occluder)
        self.inner, self.name = occluder, occluder.name
        self.seconds, self.threads = 0.0, set()
        self._lock = threading.Lock()

    def occluded(self, origins, directions):
        """(m,) bool, as the wrapped back end answers (occluder.Occluder)."""
        start = time.perf_counter()
        hits = self.inner.occluded(origins, directions)
        elapsed = time.perf_counter() - start
        with self._lock:
            self.seconds += elapsed
            self.threads.add(threading.get_ident())
        return hits

    def intersect(self, origins, directions):
        """RayHits, as the wrapped back end answers (occluder.Intersector; the bounce gather's query)."""
        start = time.perf_counter()
        hits = self.inner.intersect(origins, directions)
        elapsed = time.perf_counter() - start
        with self._lock:
            self.seconds += elapsed
            self.threads.add(threading.get_ident())
        return hits

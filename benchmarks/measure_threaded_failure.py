"""How many blocks a two-worker bake traces when its progress callback raises at the first block.

    .venv/bin/python benchmarks/measure_threaded_failure.py

40 one-point blocks over a plane; the figure is the number of Embree calls (one per block).
Issue 12: before the fix all 40 of 40 were traced before the error surfaced.
"""

import os
import sys
import threading

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer  # noqa: E402
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder  # noqa: E402
from shprt_addon.raytrace.triangle_scene import TriangleScene  # noqa: E402


class Counting:
    def __init__(self, inner):
        self.inner, self.calls, self.lock = inner, 0, threading.Lock()
        self.centre, self.diagonal, self.to_unit = inner.centre, inner.diagonal, inner.to_unit

    def occluded(self, origins, directions):
        with self.lock:
            self.calls += 1
        return self.inner.occluded(origins, directions)


def main():
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    occluder = Counting(EmbreeOccluder(TriangleScene(v, [[0, 1, 2], [0, 2, 3]])))

    def progress(done, total):
        raise RuntimeError("progress failed")
    try:
        bake_transfer(np.zeros((40, 3)), np.tile([0, 0, 1.0], (40, 1)), occluder, TransferSettings(rays=64),
                      rays_per_block=64, workers=2, progress=progress)
    except RuntimeError:
        pass
    print(f"blocks traced before the error surfaced: {occluder.calls} of 40")


if __name__ == "__main__":
    main()

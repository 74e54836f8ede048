"""Benchmark: projecting synthetic equirect maps of 1k x 512, 4k x 2k and 8k x 4k to SH.

Reports the median wall time of several runs and the peak memory allocated beyond
the image (tracemalloc sees numpy's allocations). The goal on the project's 2-core
machine: <= 0.5 s and <= 512 MB for 8k x 4k. This is a benchmark, not a test: the
machine is shared and noisy, so no test asserts a time.

Usage: .venv/bin/python benchmarks/bench_projection.py [--runs 5] [--bands 3] [--json OUT]
"""

import argparse
import json
import os
import statistics
import sys
import time
import tracemalloc

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from shprt_addon.core.env.projection import project_equirect  # noqa: E402

SIZES = [(1024, 512), (4096, 2048), (8192, 4096)]


def synthetic_map(width, height):
    """RGBA float32, as Blender's image.pixels gives it: a sky gradient plus a 1e5 sun."""
    rng = np.random.default_rng(width)
    image = rng.random((height, width, 4), dtype=np.float32)
    image[height * 3 // 4: height * 3 // 4 + 4, width // 3: width // 3 + 4, :3] = 1e5
    return image


def measure(width, height, bands, runs):
    image = synthetic_map(width, height)
    project_equirect(image, bands)                 # warm-up: BLAS threads, page faults
    seconds = []
    for _ in range(runs):
        start = time.perf_counter()
        project_equirect(image, bands)
        seconds.append(time.perf_counter() - start)
    tracemalloc.start()
    project_equirect(image, bands)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return {"width": width, "height": height, "bands": bands, "image_mb": image.nbytes / 2**20,
            "median_seconds": statistics.median(seconds), "min_seconds": min(seconds),
            "peak_extra_mb": peak / 2**20}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--bands", type=int, default=3)
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    print(f"{'size':>12} {'image MB':>9} {'median s':>9} {'min s':>7} {'peak extra MB':>14}")
    for width, height in SIZES:
        row = measure(width, height, args.bands, args.runs)
        rows.append(row)
        print(f"{width:>6}x{height:<5} {row['image_mb']:>9.0f} {row['median_seconds']:>9.3f} "
              f"{row['min_seconds']:>7.3f} {row['peak_extra_mb']:>14.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()

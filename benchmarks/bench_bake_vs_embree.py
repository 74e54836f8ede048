"""Benchmark 1 of the Bake issue: bake rays/s divided by raw embreex occlusion rays/s.

Same scene (Suzanne subdivided 3 times, over a plane), same rays, same process,
same threads: the raw run traces exactly the rays the bake traces (they are
generated once beforehand, block by block, and not timed), so the ratio measures
everything the bake adds per ray: making directions and origins, projecting onto
SH, rotating to world space. The goal is >= 0.95; below 0.85 is a defect.
The machine is shared and noisy: each figure is the median of several
alternating runs, as a wall-clock ratio and as a CPU-time ratio (process_time over
every thread of the process, which other jobs on the machine disturb less).

Usage: .venv/bin/python benchmarks/bench_bake_vs_embree.py [--rays 256] [--runs 5] [--levels 3] [--traversal watertight|fast]
"""

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.scene.bake_inputs import gather_targets  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer  # noqa: E402
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder  # noqa: E402
from shprt_addon.raytrace.occluder import SceneOccluder  # noqa: E402
from shprt_addon.raytrace.triangle_scene import TriangleScene, merge_triangle_sets  # noqa: E402
from shprt_addon.raytrace.traversal import DEFAULT_TRAVERSAL, TRAVERSAL_NAMES  # noqa: E402


class _Recorder(SceneOccluder):
    """Wraps an occluder (its frame too) and keeps the rays of each block (to replay them untimed)."""

    name = "recorder"

    def __init__(self, occluder):
        super().__init__(occluder)
        self.inner = occluder
        self.rays = []

    def occluded(self, origins, directions):
        self.rays.append((origins.copy(), directions.copy()))
        return self.inner.occluded(origins, directions)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--sampler", default="fibonacci")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--traversal", choices=TRAVERSAL_NAMES, default=DEFAULT_TRAVERSAL,
                        help="Embree's traversal for both the raw and the bake's rays")
    parser.add_argument("--json")
    args = parser.parse_args()

    suzanne, ground = suzanne_on_plane(args.levels)
    targets = gather_targets([suzanne, ground], bpy.context.evaluated_depsgraph_get())
    vertices, triangles = merge_triangle_sets([(t.arrays.positions, t.arrays.triangles) for t in targets])
    occluder = EmbreeOccluder(TriangleScene(vertices, triangles), traversal=args.traversal)
    points = np.concatenate([t.samples.positions for t in targets])
    normals = np.concatenate([t.samples.normals for t in targets])
    # Each point's local scale, move into its faces and face normal, as bake_job passes them.
    surface = {name: np.concatenate([getattr(t.samples, name) for t in targets])
               for name in ("spacing", "inward", "face_normals")}
    settings = TransferSettings(rays=args.rays, sampler=args.sampler)
    total_rays = points.shape[0] * args.rays

    # The rays of the bake, block by block, exactly as bake_transfer makes them.
    recorder = _Recorder(occluder)
    bake_transfer(points, normals, recorder, settings, workers=1, **surface)
    blocks = recorder.rays

    def raw_run():
        with ThreadPoolExecutor(args.workers) as pool:
            list(pool.map(lambda block: occluder.occluded(*block), blocks))

    def bake_run():
        bake_transfer(points, normals, occluder, settings, workers=args.workers, **surface)

    raw, bake, raw_cpu, bake_cpu = [], [], [], []
    raw_run(), bake_run()                      # warm-up
    for _ in range(args.runs):
        for runner, times, cpu in ((raw_run, raw, raw_cpu), (bake_run, bake, bake_cpu)):
            start, start_cpu = time.perf_counter(), time.process_time()
            runner()
            times.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
    raw_rate = total_rays / statistics.median(raw)
    bake_rate = total_rays / statistics.median(bake)
    # Each pair ran back to back, so the ratio of a pair sees the same machine load.
    paired = statistics.median(r / b for r, b in zip(raw, bake))
    # The same ratio in CPU seconds (every thread of the process): what the bake adds per ray,
    # less sensitive to other jobs on a shared machine than the wall-clock ratio.
    cpu_paired = statistics.median(r / b for r, b in zip(raw_cpu, bake_cpu))
    row = {"triangles": int(triangles.shape[0]), "points": int(points.shape[0]), "rays_per_vertex": args.rays,
           "sampler": args.sampler, "traversal": args.traversal, "workers": args.workers, "rays": total_rays,
           "raw_embree_rays_per_second": raw_rate, "bake_rays_per_second": bake_rate,
           "ratio": paired, "cpu_ratio": cpu_paired, "raw_seconds": raw, "bake_seconds": bake,
           "raw_cpu_seconds": raw_cpu, "bake_cpu_seconds": bake_cpu, "load_average": os.getloadavg()[0]}
    print(f"{triangles.shape[0]:,} triangles, {points.shape[0]:,} points x {args.rays} rays ({args.sampler}, "
          f"{args.traversal}, {args.workers} threads): raw embreex {raw_rate / 1e6:.2f} M rays/s, bake {bake_rate / 1e6:.2f} M rays/s, "
          f"ratio {paired:.3f} (median of {args.runs} back-to-back pairs; in CPU seconds {cpu_paired:.3f}; "
          f"load average {os.getloadavg()[0]:.1f})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(row, f, indent=2)


if __name__ == "__main__":
    main()

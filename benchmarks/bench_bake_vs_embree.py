"""Benchmark 1 of the Bake issue: bake rays/s divided by raw embreex occlusion rays/s.

Same scene (Suzanne subdivided 3 times, over a plane), same rays, same process,
same threads: the raw run traces exactly the rays the bake traces (they are
generated once beforehand, block by block, and not timed), so the ratio measures
everything the bake adds per ray: making directions and origins, projecting onto
SH, rotating to world space. The goal is >= 0.95; below 0.85 is a defect.
The machine is shared and noisy: each figure is the median of several
alternating runs, as a wall-clock ratio and as a CPU-time ratio (process_time over
every thread of the process, which other jobs on the machine disturb less).

The bake traces through the compiled packet loop where it is built (raytrace/packet_occlusion.py,
``make native``), so the raw runs are two: embreex's own loop (rtcOccluded1 ray by ray) and the
packet loop (rtcOccluded8), on the same rays. ``ratio`` compares the bake with the raw run of the
loop the bake uses (what the bake adds per ray); ``packets_speedup`` is raw embreex time over raw
packets time (the packet loop's gain alone). ``--embreex-loop`` makes the bake use embreex's loop.

Usage: .venv/bin/python benchmarks/bench_bake_vs_embree.py [--rays 256] [--runs 5] [--levels 3]
    [--traversal watertight|fast] [--embreex-loop]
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
    parser.add_argument("--embreex-loop", action="store_true",
                        help="the bake traces through embreex's loop, not the compiled packet loop")
    parser.add_argument("--json")
    args = parser.parse_args()

    suzanne, ground = suzanne_on_plane(args.levels)
    targets = gather_targets([suzanne, ground], bpy.context.evaluated_depsgraph_get())
    vertices, triangles = merge_triangle_sets([(t.arrays.positions, t.arrays.triangles) for t in targets])
    triangle_scene = TriangleScene(vertices, triangles)
    occluder = EmbreeOccluder(triangle_scene, traversal=args.traversal, packets=not args.embreex_loop)
    embreex = EmbreeOccluder(triangle_scene, traversal=args.traversal, packets=False)
    packets = occluder if occluder.loop == "packets" else EmbreeOccluder(triangle_scene, traversal=args.traversal)
    if packets.loop != "packets":
        packets = None
        print("the packet loop is not built (make native): its row is left out")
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

    def raw_run(raw_occluder):
        with ThreadPoolExecutor(args.workers) as pool:
            list(pool.map(lambda block: raw_occluder.occluded(*block), blocks))

    def bake_run():
        bake_transfer(points, normals, occluder, settings, workers=args.workers, **surface)

    runners = {"embreex": lambda: raw_run(embreex), "bake": bake_run}
    if packets is not None:
        runners["packets"] = lambda: raw_run(packets)
    wall = {name: [] for name in runners}
    cpu = {name: [] for name in runners}
    for runner in runners.values():            # warm-up
        runner()
    for _ in range(args.runs):
        for name, runner in runners.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            runner()
            wall[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)

    def paired(times, a, b):
        # Each round ran back to back, so the ratio of a round sees the same machine load.
        return statistics.median(x / y for x, y in zip(times[a], times[b]))

    own = occluder.loop                        # the raw run of the loop the bake uses
    raw_rate = total_rays / statistics.median(wall["embreex"])
    bake_rate = total_rays / statistics.median(wall["bake"])
    row = {"triangles": int(triangles.shape[0]), "points": int(points.shape[0]), "rays_per_vertex": args.rays,
           "sampler": args.sampler, "traversal": args.traversal, "workers": args.workers, "rays": total_rays,
           "loop": own, "raw_embree_rays_per_second": raw_rate, "bake_rays_per_second": bake_rate,
           # The CPU ratio: every thread of the process, less sensitive to other jobs on a shared machine.
           "ratio": paired(wall, own, "bake"), "cpu_ratio": paired(cpu, own, "bake"),
           "ratio_vs_raw_embreex": paired(wall, "embreex", "bake"),
           "raw_seconds": wall["embreex"], "bake_seconds": wall["bake"],
           "raw_cpu_seconds": cpu["embreex"], "bake_cpu_seconds": cpu["bake"], "load_average": os.getloadavg()[0]}
    if packets is not None:
        row.update({"raw_packets_rays_per_second": total_rays / statistics.median(wall["packets"]),
                    "packets_speedup": paired(wall, "embreex", "packets"),
                    "packets_cpu_speedup": paired(cpu, "embreex", "packets"),
                    "raw_packets_seconds": wall["packets"], "raw_packets_cpu_seconds": cpu["packets"]})
    print(f"{triangles.shape[0]:,} triangles, {points.shape[0]:,} points x {args.rays} rays ({args.sampler}, "
          f"{args.traversal}, {args.workers} threads): raw embreex {raw_rate / 1e6:.2f} M rays/s, bake {bake_rate / 1e6:.2f} M rays/s "
          f"through the {own} loop, ratio to raw {own} {row['ratio']:.3f} (median of {args.runs} back-to-back rounds; "
          f"in CPU seconds {row['cpu_ratio']:.3f}; load average {os.getloadavg()[0]:.1f})")
    if packets is not None:
        print(f"raw packets {row['raw_packets_rays_per_second'] / 1e6:.2f} M rays/s: {row['packets_speedup']:.3f}x "
              f"raw embreex (in CPU seconds {row['packets_cpu_speedup']:.3f}x), same rays, same process")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(row, f, indent=2)


if __name__ == "__main__":
    main()

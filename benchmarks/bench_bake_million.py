"""Benchmark 3 of the Bake issue: a 1M-triangle mesh at 256 rays per vertex.

Suzanne subdivided 5 times (about 1M triangles, 500k vertices) on a plane, baked
through the whole Blender path (read the evaluated mesh, build Embree, trace,
write the attributes). Goal: <= 15 s wall time and <= 2 GB peak RSS (issue 17; the
Bake issue's was 30 s). The bake's stage breakdown is printed too.

Usage: .venv/bin/python benchmarks/bench_bake_million.py [--rays 256] [--traversal watertight|fast] [--json OUT]
"""

import argparse
import json
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.raytrace.traversal import DEFAULT_TRAVERSAL, TRAVERSAL_NAMES  # noqa: E402


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--levels", type=int, default=5)
    parser.add_argument("--traversal", choices=TRAVERSAL_NAMES, default=DEFAULT_TRAVERSAL)
    parser.add_argument("--json")
    args = parser.parse_args()
    suzanne, ground = suzanne_on_plane(args.levels)
    triangles = sum(len(p.vertices) - 2 for p in suzanne.data.polygons)
    before = rss_mb()
    start = time.perf_counter()
    result = bake_objects([suzanne, ground], bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=args.rays),
                          traversal=args.traversal)
    wall = time.perf_counter() - start
    row = {"triangles": triangles, "vertices": len(suzanne.data.vertices), "rays": result.rays,
           "wall_seconds": wall, "bake_seconds": result.seconds, "rays_per_second": result.rays / result.seconds,
           "peak_rss_mb": rss_mb(), "rss_before_bake_mb": before, "stages": result.stages,
           "load_average": os.getloadavg()[0], "traversal": args.traversal}
    print(f"{triangles:,} triangles, {row['vertices']:,} vertices, {result.rays:,} rays ({args.traversal}): {wall:.1f} s wall "
          f"({row['rays_per_second'] / 1e6:.2f} M rays/s over the bake itself), "
          f"peak RSS {row['peak_rss_mb']:.0f} MB (before the bake {before:.0f} MB); load average "
          f"{row['load_average']:.1f}")
    print("  stages: " + ", ".join(f"{k} {v:.2f} s" for k, v in result.stages.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(row, f, indent=2)


if __name__ == "__main__":
    main()

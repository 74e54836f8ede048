"""Issue 17's fixed cost: the stage breakdown of a short bake on the equal-error benchmark's scene.

Suzanne subdivided three times (31,658 vertices) over a 64 x 64 grid that only casts shadows
(benchmarks/bench_scenes.py, as in bench_bake_vs_cycles_ao.py), baked at ``--rays`` (16: where
the fixed cost is most of the bake) through bake_objects, ``--runs`` times after one warm-up;
prints the median of each stage of the report's ``stages`` and of the whole bake.

``--clock cpu`` (the default) times every stage with time.process_time instead of
time.perf_counter, so that other jobs on a shared machine slow the figures less: with one worker
(``--workers 1``, the default) the CPU seconds of the process are the bake's own work (Embree's
BVH build still uses its own threads). ``--clock wall`` gives the report's own wall-clock stages.
The attributes' SHA-256 is printed too, so two versions of the code can be checked for the same
bits while they are timed: run this script from each checkout, alternating.

Usage: .venv/bin/python benchmarks/bench_fixed_cost.py [--rays 16] [--runs 7] [--workers 1] [--clock cpu|wall]
"""

import argparse
import hashlib
import json
import os
import statistics
import sys
import time

# The clock is chosen before anything imports time.perf_counter by name (argparse comes later).
if not any(arg in ("wall", "--clock=wall") for arg in sys.argv[1:]):
    time.perf_counter = time.process_time

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402


def attribute_digest(mesh):
    """16 hex digits of every SHPRT attribute's values (names and bytes), in name order."""
    digest = hashlib.sha256()
    for name in sorted(mesh.attributes.keys()):
        if not name.upper().startswith(("SHPRT", "_SHPRT")):
            continue
        data = mesh.attributes[name].data
        for field, width in (("color", 4), ("value", 1), ("vector", 3)):
            values = np.empty(len(data) * width, dtype=np.float32)
            try:
                data.foreach_get(field, values)
            except (AttributeError, TypeError, RuntimeError):
                continue
            digest.update(name.encode())
            digest.update(values.tobytes())
            break
    return digest.hexdigest()[:16]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=16)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    parser.add_argument("--json")
    args = parser.parse_args()
    suzanne, ground = suzanne_on_plane(3)
    bpy.context.scene.world = bpy.data.worlds.new("White")
    occluders = bpy.data.collections.new("Occluders")
    occluders.objects.link(ground)
    settings = TransferSettings(bands=3, rays=args.rays)

    def bake():
        start = time.perf_counter()
        result = bake_objects([suzanne], bpy.context.evaluated_depsgraph_get(), settings, occluders,
                              workers=args.workers)
        return time.perf_counter() - start, result.stages

    bake()                                          # warm-up: imports, first allocations
    rows = [bake() for _ in range(args.runs)]
    figures = {"vertices": len(suzanne.data.vertices), "rays": args.rays, "workers": args.workers,
               "clock": args.clock, "runs": args.runs, "load_average": os.getloadavg()[0],
               "seconds": statistics.median(r[0] for r in rows),
               "stages": {k: statistics.median(r[1][k] for r in rows) for k in rows[0][1]},
               "digest": attribute_digest(suzanne.data)}
    print(f"{figures['vertices']:,} vertices x {args.rays} rays, {args.workers} worker(s), {args.clock} clock, "
          f"median of {args.runs} (load average {figures['load_average']:.1f}): "
          f"{1000 * figures['seconds']:.0f} ms; attributes {figures['digest']}")
    print("  " + ", ".join(f"{k} {1000 * v:.1f}" for k, v in figures["stages"].items()) + " (ms)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)


if __name__ == "__main__":
    main()

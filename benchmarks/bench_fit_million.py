"""The least-squares fit's solve at 1M triangles, measured in CPU seconds against the point bake (issue 16).

Suzanne subdivided 5 times (about 1M triangles, 500k vertices) on a plane, as
bench_bake_million.py builds it, baked three times in one process through the whole
Blender path: the point bake, `--fit least-squares` (the held-out choice decides), and
the fit forced on every object (held_out=False, so the final solve over all the surface
samples runs too). CPU time (process time, every thread), because the machine is shared
and its wall time says little; the solve's CPU seconds are the fit's own clock
(`fit_solve_cpu_seconds`: the held-out choice's solves and the final solve, no tracing).
Goal: the solve under 20 % of the 256-ray point bake.

Usage: .venv/bin/python benchmarks/bench_fit_million.py [--rays 256] [--levels 5] [--json OUT]
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake.fit_bake import FitSettings  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402


def bake(objects, rays, fit):
    cpu, wall = time.process_time(), time.perf_counter()
    result = bake_objects(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=rays), fit=fit)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    fits = {o.name: {k: v for k, v in (o.fit or {}).items()} for o in result.objects}
    return {"cpu_seconds": cpu, "wall_seconds": wall, "rays": result.rays, "stages": result.stages, "objects": fits}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--levels", type=int, default=5)
    parser.add_argument("--json")
    args = parser.parse_args()
    suzanne, ground = suzanne_on_plane(args.levels)
    triangles = sum(len(p.vertices) - 2 for p in suzanne.data.polygons)
    runs = {"point": bake([suzanne, ground], args.rays, None),
            "least-squares": bake([suzanne, ground], args.rays, FitSettings("least-squares")),
            "least-squares forced": bake([suzanne, ground], args.rays,
                                         FitSettings("least-squares", (4.0,), held_out=False))}
    point_cpu = runs["point"]["cpu_seconds"]
    print(f"Suzanne: {triangles:,} triangles, {len(suzanne.data.vertices):,} vertices, {args.rays} rays; "
          f"load average {os.getloadavg()[0]:.1f}")
    for label, run in runs.items():
        solve = sum(o.get("fit_solve_cpu_seconds", 0.0) for o in run["objects"].values())
        run["solve_cpu_seconds"] = solve
        print(f"{label}: {run['rays']:,} rays, bake {run['cpu_seconds']:.1f} CPU s ({run['wall_seconds']:.1f} s wall); "
              f"solve {solve:.2f} CPU s = {100 * solve / point_cpu:.1f} % of the point bake's CPU")
        for name, fit in run["objects"].items():
            if fit.get("fit") == "least-squares":
                print(f"  {name}: choice {fit.get('fit_choice')}, pull {fit.get('fit_pull')}, samples "
                      f"{fit.get('fit_samples'):,}, iterations {fit.get('fit_iterations')}, solve "
                      f"{fit.get('fit_solve_cpu_seconds', 0):.2f} CPU s, held out {fit.get('fit_held_out')}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"triangles": triangles, "rays": args.rays, "runs": runs}, f, indent=2, default=str)


if __name__ == "__main__":
    main()

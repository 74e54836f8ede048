"""The least-squares fit's solve at 1M triangles, measured in CPU seconds against the point bake (issue 16).

Suzanne subdivided 5 times (about 1M triangles, 500k vertices) on a plane, as
bench_bake_million.py builds it, baked three times in one process through the whole
Blender path: the point bake, `--fit least-squares` (the held-out choice decides), and
the fit forced on every object (held_out=False, so the final solve over all the surface
samples runs too). CPU time (process time, every thread), because the machine is shared
and its wall time says little; the solve's CPU seconds are the fit's own clock
(`fit_solve_cpu_seconds`: the held-out choice's solves and the final solve, no tracing).
Goal: the solve under 20 % of the 256-ray point bake.

--stage2: the point bake and a least-squares bake whose second stage is forced (these meshes'
first samples gain 0.0-0.1 %, below the 1 % that calls for it): more_min_gain -1e9, so every
object takes its 7 P samples and the choice again, and the second choice's best pull is kept
whatever its margin (a benchmark-only wrapper of choose_fit), so the final solve on all the
samples runs too: the most a stage-2 mesh's solve can cost. The tracer is wrapped to count its
CPU seconds per call, so the point bake's tracing and the samples' tracing (ray cost, not solve
cost) are reported apart from the solve (choice and CG, the fit's own clock).
--runs N repeats the pair and reports each run and the medians.

Usage: .venv/bin/python benchmarks/bench_fit_million.py [--rays 256] [--levels 5] [--stage2 [--runs N]] [--json OUT]
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import statistics  # noqa: E402

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake import bake_job  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake import fit_bake  # noqa: E402
from shprt_addon.core.bake.fit_bake import FitSettings  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402


def bake(objects, rays, fit):
    cpu, wall = time.process_time(), time.perf_counter()
    result = bake_objects(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=rays), fit=fit)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    fits = {o.name: {k: v for k, v in (o.fit or {}).items()} for o in result.objects}
    return {"cpu_seconds": cpu, "wall_seconds": wall, "rays": result.rays, "stages": result.stages, "objects": fits}


TRACE_CALLS = []          # (points, rays per point, CPU seconds) of every tracer call, in order
CHOICE_CALLS = []         # (folds given, CPU seconds) of every choose_fit call


def _timed_tracer(trace):
    def timed(positions, *args, **kwargs):
        cpu = time.process_time()
        out = trace(positions, *args, **kwargs)
        TRACE_CALLS.append((positions.shape[0], args[2].rays, time.process_time() - cpu))
        return out
    return timed


def _stage2_choice_kept(choose):
    """choose_fit, but the second stage's choice (the call given folds=) keeps its best pull: the final solve runs."""
    def forced(*args, **kwargs):
        cpu = time.process_time()
        choice = choose(*args, **kwargs)
        CHOICE_CALLS.append(("folds" in kwargs, time.process_time() - cpu))
        if "folds" in kwargs:
            choice.pull = choice.best
        return choice
    return forced


def stage2(args, objects, triangles):
    """Point bake, then stage 2 forced, --runs times; prints and returns the runs."""
    bake_job.bake_transfer = _timed_tracer(bake_job.bake_transfer)
    fit_bake.choose_fit = _stage2_choice_kept(fit_bake.choose_fit)
    forced = FitSettings("least-squares", more_min_gain=-1e9)
    runs = []
    for number in range(args.runs):
        del TRACE_CALLS[:], CHOICE_CALLS[:]
        point = bake(objects, args.rays, None)
        point_trace = sum(c for _, _, c in TRACE_CALLS)
        del TRACE_CALLS[:]
        fitted = bake(objects, args.rays, forced)
        calls = list(TRACE_CALLS)
        full = [c for n, r, c in calls if r == args.rays]
        sample_trace = sum(c for n, r, c in calls if r != args.rays)
        solve = sum(o.get("fit_solve_cpu_seconds", 0.0) for o in fitted["objects"].values())
        first = sum(c for second, c in CHOICE_CALLS if not second)
        second = sum(c for second, c in CHOICE_CALLS if second)
        run = {"load": os.getloadavg(), "point_bake_cpu": point["cpu_seconds"], "point_trace_cpu": point_trace,
               "fit_bake_cpu": fitted["cpu_seconds"], "fit_point_trace_cpu": sum(full),
               "sample_trace_cpu": sample_trace, "solve_cpu": solve, "stage1_choice_cpu": first,
               "stage2_choice_cpu": second, "pattern_and_final_solve_cpu": solve - first - second,
               "rays_point": point["rays"], "rays_fit": fitted["rays"], "objects": fitted["objects"]}
        runs.append(run)
        print(f"run {number + 1}: load {run['load'][0]:.1f}; point bake {point['cpu_seconds']:.1f} CPU s "
              f"(tracing {point_trace:.1f}); stage-2 bake {fitted['cpu_seconds']:.1f} CPU s ({fitted['rays']:,} rays; "
              f"vertices' tracing {sum(full):.1f}, samples' tracing {sample_trace:.1f}); solve {solve:.2f} CPU s "
              f"(choice 1 {first:.2f}, choice 2 {second:.2f}, patterns and final solve {solve - first - second:.2f}) "
              f"= {100 * solve / point['cpu_seconds']:.1f} % of the point bake's CPU, "
              f"{100 * solve / point_trace:.1f} % of its tracing CPU", flush=True)
        for name, fit in fitted["objects"].items():
            print(f"  {name}: pull {fit.get('fit_pull')}, samples {fit.get('fit_samples'):,}, iterations "
                  f"{fit.get('fit_iterations')}, solve {fit.get('fit_solve_cpu_seconds', 0):.2f} CPU s, "
                  f"held out {fit.get('fit_held_out')}", flush=True)
    median = {key: statistics.median(r[key] for r in runs) for key in
              ("point_bake_cpu", "point_trace_cpu", "sample_trace_cpu", "solve_cpu", "stage2_choice_cpu",
               "pattern_and_final_solve_cpu")}
    print(f"Suzanne: {triangles:,} triangles, {args.rays} rays, {args.runs} run(s), medians: point bake "
          f"{median['point_bake_cpu']:.1f} CPU s (tracing {median['point_trace_cpu']:.1f}), samples' tracing "
          f"{median['sample_trace_cpu']:.1f}, solve {median['solve_cpu']:.2f} = "
          f"{100 * median['solve_cpu'] / median['point_bake_cpu']:.1f} % of the point bake's CPU")
    return {"triangles": triangles, "rays": args.rays, "stage2_runs": runs, "medians": median}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--levels", type=int, default=5)
    parser.add_argument("--stage2", action="store_true", help="force the second stage (see the docstring)")
    parser.add_argument("--runs", type=int, default=1, help="with --stage2: this many point/stage-2 pairs")
    parser.add_argument("--json")
    args = parser.parse_args()
    suzanne, ground = suzanne_on_plane(args.levels)
    triangles = sum(len(p.vertices) - 2 for p in suzanne.data.polygons)
    if args.stage2:
        out = stage2(args, [suzanne, ground], triangles)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(out, f, indent=2, default=str)
        return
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

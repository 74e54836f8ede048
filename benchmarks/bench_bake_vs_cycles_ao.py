"""Benchmark 2 of the Bake issue: equal-error speed against Cycles' own AO vertex bake.

Scene: Suzanne subdivided three times (31k vertices), resting on a plane. The
reference is the mean of two high-sample Cycles AO bakes with different seeds;
half the RMS of their difference is the reference's own noise (Cycles' samples are
low-discrepancy, so the independent-sample formula would overstate it). Cycles, with adaptive sampling off,
bakes AO at several sample counts; shprt bakes its full 9-coefficient transfer at
several ray counts, and its AO is T_0 / 0.886227. For each, the AO RMSE against the
reference (the reference's own noise removed in quadrature) and the wall time are
recorded; the time each needs to reach the same RMSE is interpolated log-log, and
the speed ratio is reported at two error levels. With ``--runs N`` the timed rows
(not the reference) run N times in turn, and each ratio is given as the median and
the range over the runs; every shprt row keeps its bake's stage breakdown (the
report's ``stages``). ``--traversal watertight,fast`` bakes the shprt rows with each of
Embree's traversals (raytrace/traversal.py) against the same Cycles rows, each with its ratios;
``--denoise`` adds, for each traversal, the same rows baked with ``bake --denoise``
(core/bake/denoise.py), keyed ``<traversal>+denoise``.

The shprt rows are also measured against shprt's own converged answer (the mean of two
``--own-reference-rays`` bakes with different seeds, its noise removed the same way), as the
issue measured its scan: each renderer's distance from its own converged answer, which is
its noise alone. Those ratios are ``own_ratios``. The difference between the two converged
answers (noise removed) is reported as ``converged_difference``, with the share of it that the
worst 0.1% of vertices hold (``worst_share``): it is the floor under the first measure.

Usage: .venv/bin/python benchmarks/bench_bake_vs_cycles_ao.py [--reference-samples 1024] [--runs 3]
       [--traversal watertight,fast] [--denoise] [--own-reference-rays 4096] [--json OUT]
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.scene.attributes import AO_NAME  # noqa: E402
from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.raytrace.traversal import DEFAULT_TRAVERSAL, check_traversal  # noqa: E402

CYCLES_SAMPLES = [4, 16, 64, 256]
SHPRT_RAYS = [16, 32, 64, 128, 256, 512, 1024]


def cycles_ao(obj, samples, seed=0):
    """(v,) AO baked by Cycles into a FLOAT_COLOR POINT attribute, and the bake's wall time."""
    scene = configure_cycles(bpy.context.scene, samples, seed=seed)
    start = time.perf_counter()
    (values,) = bake_vertex_colors(scene, [obj], 'AO', f"cycles_ao_{samples}_{seed}")
    seconds = time.perf_counter() - start
    return values[:, 0].astype(np.float64), seconds


def shprt_ao(obj, occluders, rays, traversal=DEFAULT_TRAVERSAL, seed=0, denoise=False):
    """(v,) AO shprt bakes (T_0 / 0.886227, the AO attribute), the bake's wall time and its stages."""
    settings = TransferSettings(bands=3, rays=rays, seed=seed)
    start = time.perf_counter()
    result = bake_objects([obj], bpy.context.evaluated_depsgraph_get(), settings, occluders, traversal=traversal,
                          denoise=denoise)
    seconds = time.perf_counter() - start
    values = np.empty(len(obj.data.vertices) * 4, dtype=np.float32)
    obj.data.color_attributes[AO_NAME].data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, 0].astype(np.float64), seconds, result.stages


def time_at_error(rows, target):
    """Log-log interpolation of seconds at RMSE ``target`` from rows of (rmse, seconds), or None."""
    rows = sorted(rows, key=lambda r: -r[0])
    for (e0, t0), (e1, t1) in zip(rows[:-1], rows[1:]):
        if e1 <= target <= e0 and e0 > e1:
            f = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    return None


def equal_error_ratios(cycles_rows, shprt_rows, levels, shprt_key, traversal, label):
    """[{rmse, cycles_seconds, shprt_seconds, speedup}] at each level: Cycles' rows by their ``rmse``,
    shprt's by ``shprt_key`` (``rmse`` against Cycles' reference, ``own_rmse`` against its own)."""
    ratios = []
    for level in levels:
        tc = time_at_error([(r["rmse"], r["seconds"]) for r in cycles_rows], level)
        ts = time_at_error([(r[shprt_key], r["seconds"]) for r in shprt_rows], level)
        ratio = tc / ts if tc and ts else None
        ratios.append({"rmse": level, "cycles_seconds": tc, "shprt_seconds": ts, "speedup": ratio})
        print(f"  at RMSE {level:.4f} ({traversal}{label}): Cycles {tc and round(tc, 2)} s, "
              f"shprt {ts and round(ts, 3)} s, speed-up {ratio and round(ratio, 1)}x")
    return ratios


def timed_rows(suzanne, occluders, rmse, reference, traversals=(DEFAULT_TRAVERSAL,), own_rmse=None):
    """Every Cycles row once and the shprt rows once per variant, and the equal-error ratios of these rows.

    traversals : variant names, a traversal (``watertight``) or a traversal with the denoise
    (``fast+denoise``).

    ``shprt`` and ``ratios`` are the first traversal's; ``by_traversal`` holds each one's rows and ratios.
    own_rmse : optional callable(values) -> (rmse, raw) against shprt's own converged answer; each
    shprt row then has ``own_rmse`` and each traversal ``own_ratios`` (Cycles' rows against Cycles').
    """
    cycles_rows = []
    for samples in CYCLES_SAMPLES:
        ao, seconds = cycles_ao(suzanne, samples)
        err, raw = rmse(ao)
        cycles_rows.append({"samples": samples, "seconds": seconds, "rmse": err, "raw_rmse": raw})
        print(f"  Cycles {samples:>5} spp: {seconds:7.2f} s, RMSE {err:.4f} (raw {raw:.4f})")
    rows = {"cycles": cycles_rows, "by_traversal": {}, "load_average": os.getloadavg()[0]}
    # The two error levels: Cycles' own at 64 and 256 samples per pixel.
    levels = [r["rmse"] for r in cycles_rows if r["samples"] in (64, 256)]
    for traversal in traversals:
        shprt_rows = []
        name, _, extra = traversal.partition("+")
        for rays in SHPRT_RAYS:
            ao, seconds, stages = shprt_ao(suzanne, occluders, rays, name, denoise=extra == "denoise")
            err, raw = rmse(ao)
            bias = float(np.mean(ao - reference))
            row = {"rays": rays, "seconds": seconds, "rmse": err, "raw_rmse": raw, "bias": bias, "stages": stages}
            own = f", own {own_rmse(ao)[0]:.4f}" if own_rmse else ""
            if own_rmse:
                row["own_rmse"] = own_rmse(ao)[0]
            shprt_rows.append(row)
            print(f"  shprt  {rays:>5} rays ({traversal}): {seconds:7.2f} s, RMSE {err:.4f} (raw {raw:.4f}{own}), "
                  f"bias {bias:+.4f}; " + ", ".join(f"{k} {v * 1e3:.0f}" for k, v in stages.items()) + " ms")
        ratios = equal_error_ratios(cycles_rows, shprt_rows, levels, "rmse", traversal, "")
        rows["by_traversal"][traversal] = {"shprt": shprt_rows, "ratios": ratios}
        if own_rmse:
            rows["by_traversal"][traversal]["own_ratios"] = equal_error_ratios(
                cycles_rows, shprt_rows, levels, "own_rmse", traversal, ", each against its own converged answer")
    rows.update(rows["by_traversal"][traversals[0]])
    return rows


def summarise(per_run, traversal, label):
    """[{rmse, median, min, max, speedups}] per error level over the runs' ratio lists."""
    summaries = []
    for i, first in enumerate(per_run[0]):
        speedups = [ratios[i]["speedup"] for ratios in per_run if ratios[i]["speedup"]]
        if not speedups:
            continue
        summary = {"rmse": first["rmse"], "median": statistics.median(speedups), "min": min(speedups),
                   "max": max(speedups), "speedups": speedups}
        summaries.append(summary)
        print(f"  at RMSE {first['rmse']:.4f} ({traversal}{label}): speed-up median {summary['median']:.1f}x "
              f"(range {summary['min']:.1f}-{summary['max']:.1f}x over {len(speedups)} runs)")
    return summaries


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference-samples", type=int, default=1024)
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--traversal", default=DEFAULT_TRAVERSAL,
                        help="comma-separated traversals to bake the shprt rows with (default watertight)")
    parser.add_argument("--denoise", action="store_true",
                        help="also bake every traversal's rows with --denoise (variants '<traversal>+denoise')")
    parser.add_argument("--own-reference-rays", type=int, default=4096,
                        help="rays of the two bakes that make shprt's own converged answer (0: leave it out)")
    parser.add_argument("--json")
    args = parser.parse_args()
    traversals = [check_traversal(name.strip()) for name in args.traversal.split(",")]
    if args.denoise:
        traversals += [f"{name}+denoise" for name in traversals]

    suzanne, ground = suzanne_on_plane(args.levels)
    bpy.context.scene.world = bpy.data.worlds.new("White")
    bpy.context.scene.world.light_settings.distance = 1000.0     # AO rays reach past the scene
    occluders = bpy.data.collections.new("Occluders")
    occluders.objects.link(ground)
    print(f"Suzanne: {len(suzanne.data.vertices):,} vertices; reference: Cycles AO at {args.reference_samples} spp")
    first, ref_seconds = cycles_ao(suzanne, args.reference_samples, seed=101)
    second, _ = cycles_ao(suzanne, args.reference_samples, seed=202)
    reference = 0.5 * (first + second)
    ref_noise = 0.5 * float(np.sqrt(np.mean((first - second) ** 2)))   # RMS noise of the mean of two
    print(f"  each reference bake took {ref_seconds:.1f} s; the reference's own RMS noise is {ref_noise:.4f}")

    def rmse(values):
        raw = float(np.sqrt(np.mean((values - reference) ** 2)))
        return math.sqrt(max(raw * raw - ref_noise * ref_noise, 0.0)), raw

    results = {"vertices": len(suzanne.data.vertices), "reference_samples": args.reference_samples,
               "reference_noise": ref_noise, "runs": []}
    own_rmse = None
    if args.own_reference_rays:
        own_first, own_seconds, _ = shprt_ao(suzanne, occluders, args.own_reference_rays, seed=101)
        own_second, _, _ = shprt_ao(suzanne, occluders, args.own_reference_rays, seed=202)
        own_reference = 0.5 * (own_first + own_second)
        own_noise = 0.5 * float(np.sqrt(np.mean((own_first - own_second) ** 2)))

        def own_rmse(values):
            raw = float(np.sqrt(np.mean((values - own_reference) ** 2)))
            return math.sqrt(max(raw * raw - own_noise * own_noise, 0.0)), raw

        # The two converged answers' difference, both noises removed, and where it lies.
        squared = (own_reference - reference) ** 2
        raw = float(np.sqrt(np.mean(squared)))
        difference = math.sqrt(max(raw * raw - ref_noise ** 2 - own_noise ** 2, 0.0))
        worst = max(1, squared.shape[0] // 1000)
        worst_share = float(np.sort(squared)[-worst:].sum() / squared.sum()) if squared.sum() > 0 else 0.0
        results.update({"own_reference_rays": args.own_reference_rays, "own_reference_noise": own_noise,
                        "converged_difference": difference, "converged_difference_raw": raw,
                        "worst_share": worst_share, "worst_vertices": worst})
        print(f"  shprt's own reference: two {args.own_reference_rays}-ray bakes ({own_seconds:.1f} s each), own RMS "
              f"noise {own_noise:.4f}; the converged answers differ by RMS {difference:.4f} (raw {raw:.4f}), "
              f"{100 * worst_share:.0f}% of it in the worst {worst} vertices")
    for run in range(args.runs):
        print(f"  run {run + 1} of {args.runs} (load average {os.getloadavg()[0]:.1f})")
        results["runs"].append(timed_rows(suzanne, occluders, rmse, reference, traversals, own_rmse))
    if args.runs > 1:
        kinds = [("ratios", "")] + ([("own_ratios", ", each against its own converged answer")] if own_rmse else [])
        for key, label in kinds:
            results[f"{key}_by_traversal"] = {
                traversal: summarise([r["by_traversal"][traversal][key] for r in results["runs"]], traversal, label)
                for traversal in traversals}
            results[key] = results[f"{key}_by_traversal"][traversals[0]]
    else:
        results.update(results["runs"][0])
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()

"""Which sampler gives the lowest transfer error per ray (and per second)?

For each scene, every sampler bakes the same sample points at 16 .. 1024 rays; the
error is the RMS over points and all bands**2 coefficients against a reference of
32768 stratified rays with another seed (its own error, about 2e-4, is far below
what is compared). Scenes: Suzanne subdivided twice over a plane, and the Stanford
bunny from benchmarks/data (skipped if absent). Several seeds give the spread.

Usage: .venv/bin/python benchmarks/compare_samplers.py [--json OUT]
"""

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.scene.bake_inputs import gather_targets  # noqa: E402
from shprt_addon.core.sampling.hemisphere import SAMPLERS  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer  # noqa: E402
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder  # noqa: E402
from shprt_addon.raytrace.triangle_scene import TriangleScene, merge_triangle_sets  # noqa: E402

RAYS = [16, 64, 256, 1024]
SEEDS = [1, 2, 3]
REFERENCE_RAYS = 32768
BUNNY = os.path.join(REPO, "benchmarks", "data", "meshes", "stanford-bunny_ajacobson.obj")


def scene_arrays(objects, bake_count):
    targets = gather_targets(objects, bpy.context.evaluated_depsgraph_get())
    v, t = merge_triangle_sets([(x.arrays.positions, x.arrays.triangles) for x in targets])
    points = np.concatenate([x.samples.positions for x in targets[:bake_count]])
    normals = np.concatenate([x.samples.normals for x in targets[:bake_count]])
    keep = np.random.default_rng(0).choice(len(points), min(3000, len(points)), replace=False)
    return EmbreeOccluder(TriangleScene(v, t)), points[keep], normals[keep]


def scenes():
    suzanne, ground = suzanne_on_plane(2)
    yield "suzanne_on_plane", scene_arrays([suzanne, ground], 1)
    if os.path.exists(BUNNY):
        bpy.ops.wm.read_homefile(use_empty=True)
        bpy.ops.wm.obj_import(filepath=BUNNY)
        bunny = bpy.context.selected_objects[0]
        for polygon in bunny.data.polygons:
            polygon.use_smooth = True
        yield "bunny", scene_arrays([bunny], 1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json")
    args = parser.parse_args()
    results = []
    for name, (occluder, points, normals) in scenes():
        reference = bake_transfer(points, normals, occluder,
                                  TransferSettings(rays=REFERENCE_RAYS, sampler="stratified", seed=1234))
        print(f"{name}: {len(points)} points; RMS error of all 9 coefficients (median over seeds), ms per 1k points")
        print(f"  {'rays':>5} " + " ".join(f"{s:>22}" for s in SAMPLERS))
        for rays in RAYS:
            cells = []
            for sampler in SAMPLERS:
                errors, seconds = [], []
                for seed in SEEDS:
                    start = time.perf_counter()
                    got = bake_transfer(points, normals, occluder, TransferSettings(rays=rays, sampler=sampler, seed=seed))
                    seconds.append(time.perf_counter() - start)
                    errors.append(float(np.sqrt(np.mean((got - reference) ** 2))))
                error, ms = statistics.median(errors), 1e3 * statistics.median(seconds) / len(points) * 1000
                results.append({"scene": name, "rays": rays, "sampler": sampler, "rms_error": error,
                                "errors": errors, "ms_per_1k_points": ms})
                cells.append(f"{error:.5f} ({ms:7.1f} ms)")
            print(f"  {rays:>5} " + " ".join(f"{c:>22}" for c in cells))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()

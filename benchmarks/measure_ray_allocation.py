"""Fewer rays for the same error? Splitting the ray budget by a pilot's variance, and points proven open.

"Model only what a scene requires" (issue 17): two candidates, measured rather than assumed.

1. **Points whose whole hemisphere is open.** If every vertex of the scene lies on or
   below a point's tangent plane, none of its rays can hit anything, and the
   unoccluded-exact estimator (core/bake/transfer.py) gives its exact transfer
   without tracing. This counts how many points pass that test (brute force over the
   scene's vertices here: the upper bound of what any cheaper conservative test could
   skip) beside how many see every one of 256 rays.
2. **Rays by measured variance.** A 16-ray pilot gives each point's visible fraction V;
   a point's noise is about sqrt(V (1 - V)) n^-0.77 (the Fibonacci sampler's rate,
   docs/NOTES-bake.md), so the budget that minimises the summed squared error gives
   point i rays in proportion to (V (1 - V))^0.39 (rounded to the ladder 16 .. 512,
   pilot-open or pilot-closed points keep the pilot, unless a floor is added to the
   weight). Simulated exactly from
   per-point bakes at each ladder count (every bake is deterministic, so a point's
   error at n rays is what a mixed bake would give it), and compared with a uniform
   bake at the same total rays (interpolated log-log), AO RMSE against a reference of
   two 2048-ray bakes with different seeds (their own noise removed in quadrature).

3. **Denoising** (`bake --denoise`, core/bake/denoise.py) on the equal-error benchmark's
   scene (Suzanne subdivided 3 times over a plane, every vertex): AO RMSE with and without
   it at 32 .. 256 rays, against the same two-seed 2048-ray reference (``--denoise``; the
   filter's own measurements on other meshes are in docs/NOTES-surface.md).

Usage: .venv/bin/python benchmarks/measure_ray_allocation.py [--points 4000] [--denoise] [--json OUT]
"""

import argparse
import json
import math
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import import_obj, mesh_from_arrays, suzanne_on_plane  # noqa: E402
from mesh_files import read_off, triangulate, y_up_to_z_up  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.attributes import AO_NAME  # noqa: E402
from shprt_addon.blender.scene.bake_inputs import gather_targets  # noqa: E402
from shprt_addon.core.bake.transfer import AO_NORMALISER, TransferSettings, bake_transfer  # noqa: E402
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder  # noqa: E402
from shprt_addon.raytrace.triangle_scene import TriangleScene, merge_triangle_sets  # noqa: E402

LADDER = [16, 32, 64, 128, 256, 512]
PILOT_RAYS = 16
#: Added to the pilot's V (1 - V) before weighting: 0 trusts the pilot entirely (a point
#: whose 16 rays all escaped keeps them); larger floors move towards the uniform bake.
WEIGHT_FLOORS = (0.0, 0.02, 0.1)
REFERENCE_RAYS = 2048
#: The Fibonacci sampler's error falls as rays^-0.77 (docs/NOTES-bake.md): the optimal
#: budget gives rays in proportion to the noise scale to the power 2 / (1 + 2 * 0.77).
ALLOCATION_POWER = 2.0 / (1.0 + 2.0 * 0.77)
BUNNY = os.path.join(REPO, "benchmarks", "data", "meshes", "stanford-bunny_ajacobson.obj")
ARMADILLO = os.path.join(REPO, "benchmarks", "data", "meshes", "armadillo_52k_cgal.off")
SAMPLE = os.path.join(REPO, "sample_scenes", "shprt_sample.blend")


def scene_arrays(objects, baked):
    """(occluder, points, normals, scene vertices) of objects, the first ``baked`` of them traced."""
    targets = gather_targets(objects, bpy.context.evaluated_depsgraph_get())
    v, t = merge_triangle_sets([(x.arrays.positions, x.arrays.triangles) for x in targets])
    points = np.concatenate([x.samples.positions for x in targets[:baked]])
    normals = np.concatenate([x.samples.normals for x in targets[:baked]])
    return EmbreeOccluder(TriangleScene(v, t)), points, normals, v


def scenes():
    suzanne, ground = suzanne_on_plane(3)
    yield "Suzanne (subdiv 3) over a plane", scene_arrays([suzanne, ground], 1)
    bpy.ops.wm.read_homefile(use_empty=True)
    yield "Stanford bunny", scene_arrays([import_obj(BUNNY)], 1)
    bpy.ops.wm.read_homefile(use_empty=True)
    v, faces = read_off(ARMADILLO)
    yield "armadillo", scene_arrays([mesh_from_arrays("armadillo", y_up_to_z_up(v), triangulate(faces))], 1)
    bpy.ops.wm.open_mainfile(filepath=SAMPLE, load_ui=False)
    meshes = [o for o in bpy.context.scene.objects if o.type == 'MESH']
    yield "sample scene", scene_arrays(meshes, len(meshes))


def provably_open(points, normals, vertices, chunk=256):
    """(n,) bool: every scene vertex lies on or below the point's tangent plane (no ray can hit)."""
    out = np.empty(len(points), dtype=bool)
    for a in range(0, len(points), chunk):
        n, p = normals[a:a + chunk], points[a:a + chunk]
        heights = vertices @ n.T - np.einsum("ij,ij->i", p, n)[None]      # (v, chunk)
        out[a:a + chunk] = heights.max(axis=0) <= 0.0
    return out


def rmse_at(rows, rays):
    """Log-log interpolation of the uniform bake's RMSE at ``rays`` from (rays, rmse) rows."""
    xs, ys = np.log([r for r, _ in rows]), np.log([e for _, e in rows])
    return float(np.exp(np.interp(math.log(rays), xs, ys)))


def denoise_rows():
    """AO RMSE of the benchmark scene's Suzanne with and without --denoise at a few ray counts."""
    suzanne, ground = suzanne_on_plane(3)
    collection = bpy.data.collections.new("Occluders")
    collection.objects.link(ground)

    def ao(rays, seed=0, denoise=False):
        bake_objects([suzanne], bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=rays, seed=seed),
                     collection, denoise=denoise)
        values = np.empty(len(suzanne.data.vertices) * 4, dtype=np.float32)
        suzanne.data.color_attributes[AO_NAME].data.foreach_get("color", values)
        return values.reshape(-1, 4)[:, 0].astype(np.float64)

    first, second = ao(REFERENCE_RAYS, 1001), ao(REFERENCE_RAYS, 1002)
    reference, noise = 0.5 * (first + second), 0.5 * float(np.sqrt(np.mean((first - second) ** 2)))
    rows = []
    for rays in (32, 64, 128, 256):
        plain, filtered = (math.sqrt(max(float(np.mean((ao(rays, denoise=d) - reference) ** 2)) - noise ** 2, 0.0))
                           for d in (False, True))
        rows.append({"rays": rays, "rmse": plain, "denoised_rmse": filtered})
        print(f"  {rays} rays: AO RMSE {plain:.4f}, with --denoise {filtered:.4f}")
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=4000)
    parser.add_argument("--denoise", action="store_true", help="measure only --denoise on the benchmark scene")
    parser.add_argument("--json")
    args = parser.parse_args()
    if args.denoise:
        print("Suzanne (subdiv 3) over a plane, every vertex, with and without --denoise:")
        rows = denoise_rows()
        if args.json:
            with open(args.json, "w") as f:
                json.dump(rows, f, indent=2)
        return
    results = []
    for name, (occluder, points, normals, vertices) in scenes():
        keep = np.random.default_rng(0).choice(len(points), min(args.points, len(points)), replace=False)
        points, normals = points[keep], normals[keep]
        ao = {r: bake_transfer(points, normals, occluder, TransferSettings(rays=r))[:, 0] / AO_NORMALISER
              for r in LADDER}
        first, second = (bake_transfer(points, normals, occluder, TransferSettings(rays=REFERENCE_RAYS, seed=s))
                         [:, 0] / AO_NORMALISER for s in (1001, 1002))
        reference = 0.5 * (first + second)
        noise = 0.5 * float(np.sqrt(np.mean((first - second) ** 2)))

        def rmse(values):
            return math.sqrt(max(float(np.mean((values - reference) ** 2)) - noise ** 2, 0.0))

        uniform = [(r, rmse(ao[r])) for r in LADDER]
        open_test = provably_open(points, normals, vertices)
        all_visible = ao[256] == 1.0
        row = {"scene": name, "points": len(points), "reference_noise": noise, "uniform": uniform,
               "provably_open_share": float(open_test.mean()), "all_256_visible_share": float(all_visible.mean()),
               "allocations": []}
        print(f"{name}: {len(points)} points; provably open {open_test.mean():.1%}, all 256 rays visible "
              f"{all_visible.mean():.1%}")
        print("  uniform: " + ", ".join(f"{r} rays {e:.4f}" for r, e in uniform))
        pilot = np.clip(ao[PILOT_RAYS], 0.0, 1.0)
        for floor, mean_rays in ((f, m) for f in WEIGHT_FLOORS for m in (64, 256)):
            weight = (pilot * (1.0 - pilot) + floor) ** ALLOCATION_POWER
            # Scale the weights so that the mean of the rounded counts meets the budget.
            scale_low, scale_high = 0.0, 1e6
            for _ in range(60):
                scale = 0.5 * (scale_low + scale_high)
                wanted = np.clip(scale * weight, PILOT_RAYS, LADDER[-1])
                counts = np.array(LADDER)[np.clip(np.searchsorted(LADDER, wanted), 0, len(LADDER) - 1)]
                counts[weight == 0.0] = PILOT_RAYS
                cost = np.where(counts == PILOT_RAYS, PILOT_RAYS, PILOT_RAYS + counts).mean()
                scale_low, scale_high = (scale, scale_high) if cost < mean_rays else (scale_low, scale)
            mixed = np.choose(np.searchsorted(LADDER, counts), [ao[r] for r in LADDER])
            error = rmse(mixed)
            equal = rmse_at(uniform, cost)
            # The uniform bake's rays for the same error: what the allocation saves.
            rows = sorted(uniform, key=lambda r: -r[1])
            needed = float(np.exp(np.interp(-math.log(error), [-math.log(e) for _, e in rows],
                                            [math.log(r) for r, _ in rows])))
            row["allocations"].append({"floor": floor, "mean_rays": cost, "rmse": error, "uniform_rmse_same_rays": equal,
                                       "uniform_rays_same_rmse": needed})
            print(f"  by variance (floor {floor}), {cost:.0f} rays/point on average: RMSE {error:.4f} (uniform at the same rays "
                  f"{equal:.4f}; uniform needs {needed:.0f} rays for it: {needed / cost:.2f}x)")
        results.append(row)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()

"""Surface error at equal rays: the point bake against the least-squares fit (docs/NOTES-surface.md).

For each mesh (the sample scene's pillar, a low-poly cube on a plane, a ~500-triangle
decimated Suzanne, Suzanne subdivided twice and the Stanford bunny, each lit by an
HDRI world, the sample scene by its own), at each ray count, it bakes the point and
the least-squares fits (core/bake/fit_bake.py) with the same total rays and measures
the surface error (core/bake/surface_error.py: the interpolated transfer against a
reference at stratified random surface points, the same points and reference for
every bake of a mesh). The low-poly meshes also sweep the least-squares settings:
the pull beta and the samples per traced point.

``--solve-cost`` instead times the least-squares solve (CG, no tracing) on synthetic
grids of growing size and the 256-ray point bake's tracing on a smaller grid, and
extrapolates both to 1M triangles.

A benchmark, not a test. Usage:
  .venv/bin/python benchmarks/surface_fit.py [--quick] [--rays 64,256] [--points 3000] [--reference-rays 4096]
  .venv/bin/python benchmarks/surface_fit.py --solve-cost
"""

import argparse
import math
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

DATA = os.path.join(REPO, "benchmarks", "data")
SAMPLE_SCENE = os.path.join(REPO, "sample_scenes", "shprt_sample.blend")
LOW_POLY_SWEEP = (64.0, 4.0, 0.25, 1 / 64)         # --sweep: each pull forced, no held-out choice


# --------------------------------------------------------------------------- scenes (bpy)

def _hdri_world(scene, name="grace_256x128.hdr"):
    import bpy
    from bench_scenes import image_world
    image_world(scene, bpy.data.images.load(os.path.join(DATA, "envmaps", name)))


def _ground(size=6.0, subdivisions=1):
    import bpy
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=size)
    bpy.context.object.name = "Ground"
    return bpy.context.object


def scene_pillar():
    import bpy
    bpy.ops.wm.open_mainfile(filepath=SAMPLE_SCENE, load_ui=False)
    return [bpy.data.objects["Pillar"]]


def scene_cube_on_plane():
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    ground = _ground(4.0, 1)                                  # 4 vertices, 2 triangles
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0.5))
    bpy.context.object.name = "Cube"                          # flat: CORNER domain
    _hdri_world(bpy.context.scene)
    return [bpy.context.object, ground]


def _suzanne(levels=0, decimate=None):
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    _ground(6.0, 8)
    bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0, 0, 1.0), rotation=(-0.35, 0, 0.3))
    suzanne = bpy.context.object
    if levels:
        modifier = suzanne.modifiers.new("Subdivision", 'SUBSURF')
        modifier.levels = modifier.render_levels = levels
        bpy.ops.object.modifier_apply(modifier="Subdivision")
    if decimate:
        modifier = suzanne.modifiers.new("Decimate", 'DECIMATE')
        modifier.ratio = decimate
        bpy.ops.object.modifier_apply(modifier="Decimate")
    suzanne.data.shade_smooth()
    _hdri_world(bpy.context.scene)
    return suzanne


def scene_low_poly_suzanne():
    suzanne = _suzanne(decimate=0.5)                          # 968 triangles -> ~480
    suzanne.name = "SuzanneLowPoly"
    return [suzanne]


def scene_suzanne_subdiv2():
    suzanne = _suzanne(levels=2)
    suzanne.name = "SuzanneSubdiv2"
    return [suzanne]


def scene_bunny():
    import bpy
    from bench_scenes import import_obj
    bpy.ops.wm.read_homefile(use_empty=True)
    bunny = import_obj(os.path.join(DATA, "meshes", "stanford-bunny_ajacobson.obj"))
    low = min((bunny.matrix_world @ v.co).z for v in bunny.data.vertices)
    _ground(bunny.dimensions.length * 3, 8).location.z = low
    _hdri_world(bpy.context.scene)
    bunny.name = "Bunny"
    return [bunny]


LOW_POLY = {"pillar": scene_pillar, "cube_on_plane": scene_cube_on_plane, "suzanne_low_poly": scene_low_poly_suzanne}
DENSE = {"suzanne_subdiv2": scene_suzanne_subdiv2, "bunny": scene_bunny}


# --------------------------------------------------------------------------- measurement

def measure_scene(name, build, rays_list, points, reference_rays, sweep, out):
    import bpy
    from shprt_addon.blender.bake.bake_job import BakeJob
    from shprt_addon.blender.scene.world_reader import project_world
    from shprt_addon.core.bake.fit_bake import FitSettings, bake_mesh_transfer
    from shprt_addon.core.bake.surface_error import SurfacePoints, surface_error_figures
    from shprt_addon.core.bake.trace_points import scatter_to_elements
    from shprt_addon.core.bake.transfer import TransferSettings
    from shprt_addon.core.sampling.surface_points import point_trace_options

    objects = build()
    scene = bpy.context.scene
    light = project_world(scene, 3).coefficients
    job = BakeJob(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=rays_list[0]))
    try:
        for target in job.targets:
            mesh, samples = target.arrays, target.samples
            surface = SurfacePoints(mesh, points, seed=1)
            start = time.perf_counter()
            surface.trace_reference(job.occluder, 3, reference_rays, seed=1,
                                    local_geometry=bool(point_trace_options(samples)))
            reference_seconds = time.perf_counter() - start
            print(f"# {name}/{target.name}: {len(mesh.positions)} vertices, {len(mesh.triangles)} triangles, "
                  f"{samples.positions.shape[0]} traced points ({samples.domain}); reference "
                  f"{surface.positions.shape[0]} x {reference_rays} rays in {reference_seconds:.1f} s", flush=True)
            configs = [("point", FitSettings()), ("least-squares", FitSettings("least-squares"))]
            configs += [(f"forced beta={k:g}", FitSettings("least-squares", (k,), held_out=False))
                        for k in (sweep or [])]
            points_traced = samples.positions.shape[0]

            def bake(label, fit, rays):
                settings = TransferSettings(bands=3, rays=rays, seed=0)
                start = time.perf_counter()
                result = bake_mesh_transfer(mesh, samples, job.occluder, settings, fit)
                seconds = time.perf_counter() - start
                stored = scatter_to_elements(result.per_point, samples.element_to_point)
                figures = surface_error_figures(surface.interpolate(stored, samples.domain, mesh),
                                                surface.reference, light)
                details = result.details
                choice = details.get("fit_choice", "point")
                if choice == "least-squares":
                    pull = details["fit_pull"]
                    ratio = (details["fit_held_out"] or {}).get(f"beta {pull:g}")
                    ratio = "forced" if ratio is None else f"held-out {ratio:.3f}"
                    choice += f" (beta {pull:g}, {details['fit_samples']} samples, {ratio})"
                elif details.get("fit_held_out"):
                    choice += f" (held-out best {min(details['fit_held_out'].values()):.3f})"
                row = (name, target.name, len(mesh.triangles), rays_list_rays[0], label, result.rays,
                       figures["ao_rms"], figures["irradiance_rms_percent"], choice,
                       details.get("fit_solve_cpu_seconds", 0.0), seconds)
                out.append(row)
                print("| " + " | ".join(_cell(x) for x in row) + " |", flush=True)
                return result

            for rays in rays_list:
                rays_list_rays = [rays]
                for label, fit in configs:
                    result = bake(label, fit, rays)
                    if label == "least-squares" and result.rays > points_traced * rays:
                        # The point bake at the fit's total rays (rounded down to whole rays per point).
                        bake("point, equal total rays", FitSettings(), result.rays // points_traced)
    finally:
        job.discard()


def _cell(x):
    if isinstance(x, float):
        return f"{x:.4f}" if abs(x) < 100 else f"{x:.1f}"
    return str(x)


def summary(rows):
    """Per (mesh, rays): least squares (held-out choice) against the point bake at the same rays per traced
    point and at the fit's total rays."""
    print("\n| mesh | rays | point AO RMS | least-squares AO RMS | chosen | rays traced / point bake's | change | "
          "change against the point bake at equal total rays | irradiance change |")
    print("|---|---|---|---|---|---|---|---|---|")
    keyed = {(r[1], r[3], r[4]): r for r in rows}
    for (obj, rays, label), row in keyed.items():
        if label != "point":
            continue
        ls = keyed.get((obj, rays, "least-squares"))
        if ls is None:
            continue
        equal = keyed.get((obj, rays, "point, equal total rays"), row)
        print(f"| {obj} | {rays} | {row[6]:.4f} | {ls[6]:.4f} | {ls[8]} | {ls[5] / row[5]:.2f} | "
              f"{100 * (ls[6] / row[6] - 1):+.0f} % | {100 * (ls[6] / equal[6] - 1):+.0f} % ({equal[6]:.4f}) | "
              f"{100 * (ls[7] / row[7] - 1):+.0f} % |")


# --------------------------------------------------------------------------- solve cost (no bpy)

def _grid_mesh(n):
    """A bumpy n x n grid of quads (2 n^2 triangles), smooth: arrays as MeshArrays names them."""
    class Mesh:
        pass
    xs = np.linspace(-1, 1, n + 1)
    x, y = np.meshgrid(xs, xs)
    z = 0.1 * np.sin(6 * x) * np.cos(5 * y)
    v = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    t = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    mesh = Mesh()
    mesh.positions, mesh.triangles = v, t
    mesh.triangle_corners = np.arange(t.size).reshape(-1, 3)
    mesh.corner_vertices = t.ravel()
    mesh.corner_normals = np.tile([0, 0, 1.0], (t.size, 1))
    return mesh


def solve_cost():
    from shprt_addon.core.bake.fit_bake import DEFAULT_PULL, FIT_STREAM, least_squares_ray_plan
    from shprt_addon.core.bake.least_squares_fit import LeastSquaresSystem, conjugate_gradient
    from shprt_addon.core.bake.surface_error import triangle_elements
    from shprt_addon.core.bake.trace_points import choose_sample_points
    from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
    from shprt_addon.core.sampling.surface_points import area_uniform_points, interpolated_normals, \
        point_positions, triangle_areas
    from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
    from shprt_addon.raytrace.triangle_scene import TriangleScene

    print("| triangles | unknowns | samples | placing samples CPU s | system CPU s | CG CPU s | iterations |")
    print("|---|---|---|---|---|---|---|")
    measured = []
    for n in (100, 224, 400):
        mesh = _grid_mesh(n)
        samples = choose_sample_points(mesh.positions, mesh.corner_vertices, mesh.corner_normals)
        count = samples.positions.shape[0]
        _, sample_count = least_squares_ray_plan(count, 256, 8)
        unknowns = samples.element_to_point[triangle_elements('POINT', mesh.triangles, mesh.triangle_corners)]
        rng = np.random.default_rng(0)
        truth = rng.normal(size=(count, 9))
        start = time.process_time()            # what bake_mesh_transfer does besides tracing, from here
        tri, bary = area_uniform_points(mesh.positions, mesh.triangles, sample_count, 0, stream=FIT_STREAM)
        normals, usable = interpolated_normals(mesh.corner_normals, mesh.triangle_corners, tri, bary)
        positions = point_positions(mesh.positions, mesh.triangles, tri, bary)
        placing = time.process_time() - start    # the samples' positions and normals (what tracing needs)
        start = time.process_time()
        areas = triangle_areas(mesh.positions, mesh.triangles)
        weights = np.full(sample_count, areas.sum() / sample_count)
        system = LeastSquaresSystem(count, unknowns, areas, tri, bary, weights, DEFAULT_PULL)
        setup = time.process_time() - start
        values = np.einsum("nc,nck->nk", bary, truth[unknowns[tri]]) + 0.05 * rng.normal(size=(sample_count, 9))
        traced = truth + 0.05 * rng.normal(size=truth.shape)
        start = time.process_time()
        rhs = system.right_hand_side(values, traced)
        setup += time.process_time() - start
        start = time.process_time()
        _, iterations = conjugate_gradient(system, rhs, start=traced)
        cg = time.process_time() - start
        measured.append((len(mesh.triangles), placing + setup + cg, setup + cg))
        print(f"| {len(mesh.triangles)} | {count} | {sample_count} | {placing:.2f} | {setup:.2f} | {cg:.2f} | "
              f"{iterations} |", flush=True)
    # The 256-ray point bake of a grid, timed; tracing is linear in the rays.
    mesh = _grid_mesh(100)
    samples = choose_sample_points(mesh.positions, mesh.corner_vertices, mesh.corner_normals)
    occluder = EmbreeOccluder(TriangleScene(mesh.positions, mesh.triangles))
    start = time.process_time()
    bake_transfer(samples.positions, samples.normals, occluder, TransferSettings(rays=256))
    bake = time.process_time() - start
    per_triangle_bake = bake / len(mesh.triangles)
    def at_1m(column):
        slope = (measured[-1][column] - measured[0][column]) / (measured[-1][0] - measured[0][0])
        return measured[-1][column] + slope * (1_000_000 - measured[-1][0])
    solve_1m, system_1m = at_1m(1), at_1m(2)
    bake_1m = per_triangle_bake * 1_000_000
    print(f"\nCPU seconds (process time: the machine is shared, so wall time says little; the bake runs on every "
          f"core, the solve on one). 256-ray point bake of {len(mesh.triangles)} triangles: {bake:.2f} s; "
          f"extrapolated to 1M triangles (~500k vertices): {bake_1m:.0f} s. Solve extrapolated linearly to 1M "
          f"triangles: {solve_1m:.1f} s = {100 * solve_1m / bake_1m:.1f} % of the bake; without placing the samples "
          f"(the system and CG alone) {system_1m:.1f} s = {100 * system_1m / bake_1m:.1f} %.")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="low-poly meshes only, 256 rays, no sweep")
    parser.add_argument("--rays", default="64,256", help="ray counts (default 64,256)")
    parser.add_argument("--points", type=int, default=3000, help="surface-error points per mesh (default 3000)")
    parser.add_argument("--reference-rays", type=int, default=4096, help="reference rays per point (default 4096)")
    parser.add_argument("--only", help="comma-separated scene names")
    parser.add_argument("--sweep", action="store_true", help="also each candidate pull forced, on the low-poly meshes")
    parser.add_argument("--solve-cost", action="store_true", help="time the solve against the bake instead")
    args = parser.parse_args()
    if args.solve_cost:
        solve_cost()
        return
    import bpy  # noqa: F401  (bpy before the Blender layer)
    rays = [256] if args.quick else [int(r) for r in args.rays.split(",")]
    scenes = dict(LOW_POLY) if args.quick else {**LOW_POLY, **DENSE}
    if args.only:
        scenes = {k: v for k, v in scenes.items() if k in args.only.split(",")}
    print("| scene | object | triangles | rays | fit | rays traced | AO RMS | irradiance RMS % | chosen | "
          "solve CPU s | seconds |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for name, build in scenes.items():
        sweep = LOW_POLY_SWEEP if (args.sweep and name in LOW_POLY) else None
        measure_scene(name, build, rays, args.points, args.reference_rays, sweep, rows)
    summary(rows)


if __name__ == "__main__":
    main()

"""Surface error at equal rays: the point bake against the least-squares fit (docs/NOTES-surface.md).

For each mesh (the sample scene's pillar, a low-poly cube on a plane, a ~500-triangle
decimated Suzanne, Suzanne subdivided twice and the Stanford bunny, each lit by an
HDRI world, the sample scene by its own), at each ray count, it bakes the point and
the least-squares fit (core/bake/fit_bake.py) at the same rays per traced point and measures
the surface error (core/bake/surface_error.py: the interpolated transfer against a
reference at stratified random surface points, the same points and reference for
every bake of a mesh). The low-poly meshes can also sweep the least-squares settings:
each candidate pull beta forced (--sweep).

Least squares traces the point bake and its surface samples on top, so each row also
has the point bake at the fit's total rays ("point, equal total rays"), and a fit with
one sample per traced point ("least-squares, 1 sample per point": 1/8 more rays) shows
what more samples buy. The solve's cost at 1M triangles: benchmarks/bench_fit_million.py.

A benchmark, not a test. Usage:
  .venv/bin/python benchmarks/surface_fit.py [--quick] [--rays 64,256] [--points 3000] [--reference-rays 4096]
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
            configs = [("point", FitSettings()), ("least-squares", FitSettings("least-squares")),
                       ("least-squares, 1 sample per point", FitSettings("least-squares", points_per_sample=1))]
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
                    se = (details["fit_held_out"] or {}).get("standard_error")
                    ratio = "forced" if ratio is None else f"held-out {ratio:.4f} +- {se:.4f}"
                    choice += f" (beta {pull:g}, {details['fit_samples']} samples, {ratio})"
                elif details.get("fit_held_out"):
                    held = details["fit_held_out"]
                    best = min(v for k, v in held.items() if k.startswith("beta"))
                    choice += f" (held-out best {best:.4f} +- {held['standard_error']:.4f})"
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


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="low-poly meshes only, 256 rays, no sweep")
    parser.add_argument("--rays", default="64,256", help="ray counts (default 64,256)")
    parser.add_argument("--points", type=int, default=3000, help="surface-error points per mesh (default 3000)")
    parser.add_argument("--reference-rays", type=int, default=4096, help="reference rays per point (default 4096)")
    parser.add_argument("--only", help="comma-separated scene names")
    parser.add_argument("--sweep", action="store_true", help="also each candidate pull forced, on the low-poly meshes")
    args = parser.parse_args()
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

"""The speed/accuracy trade, measured: `make trade`.

Sweeps three scenes (the bundled sample scene, the Stanford bunny and the
armadillo from benchmarks/data, each under an HDRI world) over rays per vertex
(16 .. 1024), bands (1 .. 5, the float path) and methods (float, M1-M4, auto at
3 bands). Per configuration it records

- ``seconds``: tracing and projecting (the core bake; reading the scene, building
  Embree and writing attributes are a fixed cost measured once per scene:
  ``fixed_seconds``), and ``rays_per_second``;
- ``bytes_per_vertex``;
- ``ao_rmse``: AO against shprt's own 4096-ray bake (the converged AO);
- ``irradiance_rms_percent`` / ``irradiance_bias_percent``: E/pi against Cycles'
  DIFFUSE DIRECT vertex bake of the same world (128 spp), as % of the mean; this
  includes the truncation of the light to ``bands`` bands;
- ``coefficient_psnr`` and ``shaded_psnr`` of the quantized methods against the
  same bake's float transfer.

The surface error (issue 16) has rows of its own (``fit`` is ``point``,
``least-squares`` or ``denoised``; 3 bands, float, rays 16, 64, 256, 1024): the
interpolated transfer against a 4096-ray reference at SURFACE_POINTS area-uniform
points per scene (core/bake/surface_error.py), split between the measured objects by
area and pooled: ``surface_ao_rms``, ``surface_irradiance_rms_percent`` (under the
scene's world), with ``seconds`` the fit's bake (tracing, projecting and the solve),
``cpu_seconds`` its CPU time (every thread: what the plot's surface row uses, as wall time
on a shared machine says little) and ``rays_traced`` what it traced (least squares traces
more than the point bake).
The other rows have ``fit`` ``point`` and no surface figures.

Writes docs/trade.csv and the plots docs/trade_error_vs_time.png (with a third row:
the surface AO error of the three fits) and docs/trade_error_vs_bytes.png (Pareto
fronts marked). A benchmark, not a test.

Usage: .venv/bin/python benchmarks/trade.py [--quick] [--surface-only]
  --surface-only: measure only the surface rows and replace them in OUT/trade.csv.
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import image_world, import_obj, mesh_from_arrays  # noqa: E402
from mesh_files import read_off, y_up_to_z_up  # noqa: E402
from shprt_addon.blender.bake.bake_job import BakeJob  # noqa: E402
from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles  # noqa: E402
from shprt_addon.core.bands import bands_from_n_coeffs  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.codec.compression import CompressionSettings  # noqa: E402
from shprt_addon.core.codec.metrics import coefficient_errors, shaded_errors  # noqa: E402
from shprt_addon.core.bake.trace_points import scatter_to_elements  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer  # noqa: E402
from shprt_addon.core.colour import luminance  # noqa: E402
from shprt_addon.core.bake.transfer import AO_NORMALISER  # noqa: E402

DATA = os.path.join(REPO, "benchmarks", "data")
RAYS = [16, 32, 64, 128, 256, 512, 1024]
BANDS = [1, 2, 3, 4, 5]
METHODS = [("M1", "midrise", 48), ("M2", "midrise", 48), ("M3", "midrise", 48), ("M4", "midrise", 48),
           ("auto", "midrise", 32), ("auto", "midrise", 48), ("auto", "midrise", 64)]
REFERENCE_RAYS = 4096
CYCLES_SAMPLES = 128
SURFACE_RAYS = [16, 64, 256, 1024]
SURFACE_POINTS = 2000           # per scene, split by area; at least SURFACE_MIN_POINTS per object
SURFACE_MIN_POINTS = 200
FITS = ("point", "least-squares", "denoised")
COLUMNS = ["scene", "rays", "bands", "method", "fit", "seconds", "fixed_seconds", "rays_per_second",
           "bytes_per_vertex", "ao_rmse", "irradiance_rms_percent", "irradiance_bias_percent", "coefficient_psnr",
           "shaded_psnr", "rays_traced", "cpu_seconds", "surface_ao_rms", "surface_irradiance_rms_percent"]


def hdri_world(name):
    """The scene's world: Blender's bundled studio-light HDRI ``name`` (Closest interpolation)."""
    folder = bpy.utils.system_resource('DATAFILES', path='studiolights/world')
    return image_world(bpy.context.scene, bpy.data.images.load(os.path.join(folder, name)), name)


def ground_under(obj):
    """A grid under an object's lowest point, as an occluder (it is not measured)."""
    corners = np.array([obj.matrix_world @ __import__("mathutils").Vector(c) for c in obj.bound_box])
    size = 3 * float(np.max(corners.max(0) - corners.min(0)))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=32, y_subdivisions=32, size=size,
                                    location=(*corners.mean(0)[:2], corners[:, 2].min()))
    return bpy.context.object


def scenes():
    """(name, measured objects, all objects) after setting up each scene."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(REPO, "sample_scenes", "shprt_sample.blend"))
    objects = [o for o in bpy.context.scene.objects if o.type == 'MESH']
    yield "sample", [o for o in objects if o.name != "Pillar"], objects
    bunny_path = os.path.join(DATA, "meshes", "stanford-bunny_ajacobson.obj")
    if os.path.exists(bunny_path):
        bpy.ops.wm.read_homefile(use_empty=True)
        hdri_world("forest.exr")
        bunny = import_obj(bunny_path)
        yield "bunny", [bunny], [bunny, ground_under(bunny)]
    armadillo_path = os.path.join(DATA, "meshes", "armadillo_52k_cgal.off")
    if os.path.exists(armadillo_path):
        bpy.ops.wm.read_homefile(use_empty=True)
        hdri_world("courtyard.exr")
        vertices, faces = read_off(armadillo_path)
        vertices = y_up_to_z_up(vertices)
        armadillo = mesh_from_arrays("Armadillo", vertices, faces)
        yield "armadillo", [armadillo], [armadillo, ground_under(armadillo)]


def cycles_irradiance(objects):
    """Per measured object, (v,) luminance of Cycles' DIFFUSE DIRECT bake (= E / pi)."""
    scene = configure_cycles(bpy.context.scene, CYCLES_SAMPLES)
    return [bake_vertex_colors(scene, [obj], 'DIFFUSE', "cycles_diffuse", {'DIRECT'}, keep=False)[0][:, :3]
            .astype(np.float64) for obj in objects]


def pareto(points):
    """Indices of the points not dominated in (cost, error), both lower is better."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


class SceneInputs:
    """What every configuration of one scene is measured from: the measured objects' sample
    points (the bake's own), Cycles' irradiance there, the converged AO and the lights."""

    def __init__(self, measured, objects):
        depsgraph = bpy.context.evaluated_depsgraph_get()
        start = time.perf_counter()
        job = BakeJob(objects, depsgraph, TransferSettings(rays=16))
        self.fixed_seconds = time.perf_counter() - start
        self.occluder = job.occluder
        targets = {t.name: t for t in job.targets}
        self.chosen = [targets[o.name] for o in measured]
        self.points = np.concatenate([t.samples.positions for t in self.chosen])
        self.normals = np.concatenate([t.samples.normals for t in self.chosen])
        self.splits = np.cumsum([0] + [t.samples.positions.shape[0] for t in self.chosen])
        self.cycles = np.concatenate(cycles_irradiance(measured))
        self.cycles_mean = float(np.mean(luminance(self.cycles)))
        reference = self.bake(TransferSettings(bands=1, rays=REFERENCE_RAYS, seed=77))
        self.reference_ao = np.concatenate(self.per_vertex(reference))[:, 0] / AO_NORMALISER
        self.lights = {b: project_world(bpy.context.scene, b).coefficients for b in BANDS}

    def bake(self, settings):
        """(points, bands**2) transfer of the sample points."""
        return bake_transfer(self.points, self.normals, self.occluder, settings)

    def per_vertex(self, per_point):
        """Per measured object, its (v, k) values per vertex from (points, k) values per point."""
        return [scatter_to_elements(per_point[a:b], t.samples.element_to_point)
                for t, a, b in zip(self.chosen, self.splits[:-1], self.splits[1:])]


def configurations(bands):
    """[(method, CompressionSettings or None)]: the float path, and the methods at 3 bands."""
    return [("float", None)] + ([(m, CompressionSettings(m, q, b)) for m, q, b in METHODS] if bands == 3 else [])


def stored(inputs, per_point, transfer, compression):
    """(method, decoded (v, k) transfer, bytes per vertex, PSNR figures) of one way to store it."""
    if compression is None:
        return "float", transfer, 4 * transfer.shape[1], {}
    bands = bands_from_n_coeffs(transfer.shape[1])
    # One codec per mesh, as a bake makes them.
    codecs = [(compression.design(x), x) for x in inputs.per_vertex(per_point)]
    decoded = np.concatenate([c.decode(c.encode(x)) for c, x in codecs])
    figures = {"coefficient_psnr": float(np.mean([coefficient_errors(x, c.decode(c.encode(x)))["coefficient_psnr"]
                                                  for c, x in codecs])),
               "shaded_psnr": shaded_errors(transfer, decoded, inputs.lights[bands])["shaded_psnr"]}
    return codecs[0][0].method, decoded, codecs[0][0].bytes_per_vertex, figures


def error_figures(inputs, decoded, bands):
    """AO RMSE against the converged bake, irradiance RMS and bias (% of the mean) against Cycles."""
    difference = luminance(decoded @ inputs.lights[bands] / math.pi - inputs.cycles)
    ao = decoded[:, 0] / AO_NORMALISER
    return {"ao_rmse": float(np.sqrt(np.mean((ao - inputs.reference_ao) ** 2))),
            "irradiance_rms_percent": 100 * float(np.sqrt(np.mean(difference ** 2))) / inputs.cycles_mean,
            "irradiance_bias_percent": 100 * float(np.mean(difference)) / inputs.cycles_mean}


def measure_scene(scene_name, measured, objects, rays_list):
    """The CSV rows of one scene: every bands, rays and method."""
    inputs = SceneInputs(measured, objects)
    print(f"{scene_name}: {inputs.points.shape[0]:,} points; fixed cost {inputs.fixed_seconds:.2f} s")
    rows = []
    for bands in BANDS:
        for rays in rays_list:
            start = time.perf_counter()
            per_point = inputs.bake(TransferSettings(bands=bands, rays=rays))
            seconds = time.perf_counter() - start
            transfer = np.concatenate(inputs.per_vertex(per_point))
            for _, compression in configurations(bands):
                method, decoded, size, psnr = stored(inputs, per_point, transfer, compression)
                r = {"scene": scene_name, "rays": rays, "bands": bands, "method": method,
                     "seconds": seconds, "fixed_seconds": inputs.fixed_seconds,
                     "rays_per_second": inputs.points.shape[0] * rays / seconds, "bytes_per_vertex": size,
                     **error_figures(inputs, decoded, bands),
                     "coefficient_psnr": psnr.get("coefficient_psnr", ""), "shaded_psnr": psnr.get("shaded_psnr", "")}
                rows.append(r)
                print(f"  {bands} bands {rays:>5} rays {method:>7}: {seconds:6.2f} s, {size:>3} B, "
                      f"AO RMSE {r['ao_rmse']:.4f}, irradiance {r['irradiance_rms_percent']:5.2f}% "
                      f"(bias {r['irradiance_bias_percent']:+.2f}%)")
    return rows


def measure_surface(scene_name, measured, objects, rays_list):
    """The surface-error rows of one scene: the point, least-squares and denoised bakes at each ray count."""
    from shprt_addon.core.bake.denoise import denoise_mesh_transfer
    from shprt_addon.core.bake.fit_bake import FitSettings, bake_mesh_transfer
    from shprt_addon.core.bake.surface_error import SurfacePoints, surface_error_figures
    from shprt_addon.core.sampling.surface_points import point_trace_options, triangle_areas
    job = BakeJob(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=16))
    try:
        targets = {t.name: t for t in job.targets}
        chosen = [targets[o.name] for o in measured]
        areas = [float(triangle_areas(t.arrays.positions, t.arrays.triangles).sum()) for t in chosen]
        light = project_world(bpy.context.scene, 3).coefficients
        surfaces = []
        for target, area in zip(chosen, areas):
            count = max(SURFACE_MIN_POINTS, round(SURFACE_POINTS * area / sum(areas)))
            surface = SurfacePoints(target.arrays, count, seed=1)
            surface.trace_reference(job.occluder, 3, REFERENCE_RAYS, seed=1,
                                    local_geometry=bool(point_trace_options(target.samples)))
            surfaces.append(surface)
        rows = []
        for rays in rays_list:
            settings = TransferSettings(bands=3, rays=rays, seed=0)
            figures = {fit: [] for fit in FITS}         # per fit: (points, ao_rms, irradiance %, seconds, rays)
            for target, surface in zip(chosen, surfaces):
                for fit in ("point", "least-squares"):
                    start, cpu = time.perf_counter(), time.process_time()
                    result = bake_mesh_transfer(target.arrays, target.samples, job.occluder, settings,
                                                FitSettings(fit))
                    spent = (time.perf_counter() - start, time.process_time() - cpu)
                    versions = [(fit, result.per_point, spent)]
                    if fit == "point":                  # the denoised bake filters this same point bake
                        start, cpu = time.perf_counter(), time.process_time()
                        filtered = denoise_mesh_transfer(result.per_point, target.arrays, target.samples, rays)
                        versions.append(("denoised", filtered, (spent[0] + time.perf_counter() - start,
                                                                spent[1] + time.process_time() - cpu)))
                    for name, per_point, spent in versions:
                        stored_values = scatter_to_elements(per_point, target.samples.element_to_point)
                        error = surface_error_figures(surface.interpolate(stored_values, target.samples.domain,
                                                                          target.arrays), surface.reference, light)
                        figures[name].append((surface.reference.shape[0], error["ao_rms"],
                                              error["irradiance_rms_percent"] or 0.0, spent, result.rays))
            for fit in FITS:
                n = np.array([f[0] for f in figures[fit]], dtype=float)
                pooled = [math.sqrt(float(np.sum(n * np.array([f[i] for f in figures[fit]]) ** 2) / n.sum()))
                          for i in (1, 2)]       # pooled over every object's points (they are spread by area)
                seconds, traced = sum(f[3][0] for f in figures[fit]), sum(f[4] for f in figures[fit])
                r = {"scene": scene_name, "rays": rays, "bands": 3, "method": "float", "fit": fit, "seconds": seconds,
                     "cpu_seconds": sum(f[3][1] for f in figures[fit]),
                     "rays_per_second": traced / seconds, "bytes_per_vertex": 36, "rays_traced": traced,
                     "surface_ao_rms": pooled[0], "surface_irradiance_rms_percent": pooled[1]}
                rows.append(r)
                print(f"  surface {rays:>5} rays {fit:>13}: {seconds:6.2f} s ({r['cpu_seconds']:.2f} CPU s), {traced:,} rays, "
                      f"surface AO RMS {r['surface_ao_rms']:.4f}, irradiance {r['surface_irradiance_rms_percent']:.2f}%",
                      flush=True)
        return rows
    finally:
        job.discard()


def write_csv(rows, path):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, restval="")
        writer.writeheader()
        writer.writerows(rows)


def read_csv(path):
    with open(path) as f:
        return [dict(r, bands=int(r["bands"]), fit=r.get("fit") or "point") for r in csv.DictReader(f)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer ray counts (a smoke run)")
    parser.add_argument("--out", default=os.path.join(REPO, "docs"))
    parser.add_argument("--plot-only", action="store_true", help="redraw the plots from OUT/trade.csv")
    parser.add_argument("--surface-only", action="store_true",
                        help="measure only the surface-error rows and replace them in OUT/trade.csv")
    args = parser.parse_args()
    path = os.path.join(args.out, "trade.csv")
    if args.plot_only:
        plot(read_csv(path), args.out)
        return
    rays_list = [16, 64, 256] if args.quick else RAYS
    surface_rays = [16, 64, 256] if args.quick else SURFACE_RAYS
    rows = [r for r in read_csv(path) if not r.get("surface_ao_rms")] if args.surface_only else []
    for scene_name, measured, objects in scenes():
        if not args.surface_only:
            rows += [dict(r, fit="point") for r in measure_scene(scene_name, measured, objects, rays_list)]
        # The surface rows measure every mesh of the sample scene, the 12-triangle pillar too (the low-poly
        # case least squares is for); the grounds under the bunny and the armadillo are occluders only.
        surface_measured = [o for o in objects if o.type == 'MESH'] if scene_name == "sample" else measured
        rows += measure_surface(scene_name, surface_measured, objects, surface_rays)
    write_csv(rows, path)
    plot(rows, args.out)


def _label(row):
    return row["method"] if row["bands"] == 3 else f"float, {row['bands']} band{'s' if row['bands'] > 1 else ''}"


def plot(rows, out):
    """Two figures (against time, against bytes per vertex), each with a row for AO error
    and a row for irradiance error; every configuration is a point, the Pareto front of
    all of them is the dashed line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    errors = (("ao_rmse", "AO RMSE vs 4096-ray bake"), ("irradiance_rms_percent", "irradiance RMS % vs Cycles"))
    surface_error = (("surface_ao_rms", "surface AO RMS vs 4096-ray reference"),)
    for x_key, x_label, name, y_axes in (
            ("seconds", "bake seconds (tracing and projecting)", "trade_error_vs_time.png", errors + surface_error),
            ("bytes_per_vertex", "bytes per vertex", "trade_error_vs_bytes.png", errors)):
        scenes = sorted({r["scene"] for r in rows})
        figure, axes = plt.subplots(len(y_axes), len(scenes), figsize=(5 * len(scenes), 4 * len(y_axes)),
                                    squeeze=False)
        for column, scene in enumerate(scenes):
            for row_index, (y_key, y_label) in enumerate(y_axes):
                surface = y_key.startswith("surface")
                mine = [r for r in rows if r["scene"] == scene and bool(r.get("surface_ao_rms")) == surface]
                label_of = (lambda r: r["fit"]) if surface else _label
                axis = axes[row_index][column]
                x_of = "cpu_seconds" if (surface and x_key == "seconds") else x_key
                for i, label in enumerate(sorted({label_of(r) for r in mine})):
                    pts = [(float(r[x_of]), float(r[y_key])) for r in mine if label_of(r) == label]
                    axis.scatter([p[0] for p in pts], [p[1] for p in pts], s=12, label=label,
                                 color=plt.cm.tab20(i / 20), marker="os^vD"[i % 5])
                everything = [(float(r[x_of]), float(r[y_key])) for r in mine]
                front = pareto(everything)
                axis.plot([everything[i][0] for i in front], [everything[i][1] for i in front], "k--", lw=1,
                          label="Pareto front")
                axis.set_xscale("log")
                axis.set_yscale("log")
                axis.set_title(f"{scene}: {y_label}")
                axis.set_xlabel("bake CPU seconds (every thread)" if x_of == "cpu_seconds" else x_label)
                axis.set_ylabel(y_label)
                if column == 0 and (row_index == 0 or surface):
                    axis.legend(fontsize=7, ncol=2)
        figure.tight_layout()
        figure.savefig(os.path.join(out, name), dpi=100)
        plt.close(figure)


if __name__ == "__main__":
    main()

"""Which deringing window should a bake use by default? Measured, not guessed.

For three scenes (the sample scene, the Stanford bunny and the armadillo, each of
the two decimated to about --vertices vertices and set on a ground grid that only
casts shadows; benchmarks/data/meshes) and every HDRI probe in benchmarks/data/envmaps
plus Blender's bundled studio-light HDRIs, lit as a world
Environment Texture with default mapping, strength 1 and Closest interpolation:

- shprt bakes the shadowed transfer once per scene (3 bands, --rays rays);
- each light is projected (project_world) and shaded E = T . window(L) with the
  windows none, hanning, lanczos and auto (core/sh/convolution.py
  widest_nonnegative_width: the widest Hanning width that keeps every baked vertex's
  irradiance non-negative, searched over these very transfers);
- Cycles bakes E / pi (DIFFUSE, pass_filter {'DIRECT'}, --samples spp) as the reference.

Per window it prints the share of vertices whose irradiance is negative in some
channel (core/codec/metrics.py negative_irradiance_share) and the RMS of
E/pi - Cycles as a percentage of Cycles' mean, over all vertices and channels.

Usage: .venv/bin/python benchmarks/choose_window.py [--samples 64] [--rays 256]
       [--vertices 4000] [--json OUT.json]
"""

import argparse
import glob
import json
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
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.attributes import read_transfer  # noqa: E402
from shprt_addon.blender.scene.cycles_settings import configure_cycles  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.core.codec.metrics import negative_irradiance_share  # noqa: E402
from shprt_addon.core.sh.convolution import WINDOWS, apply_window, widest_nonnegative_width  # noqa: E402

BANDS = 3
DATA = os.path.join(REPO, "benchmarks", "data")
PROBES = os.path.join(DATA, "envmaps")
MESHES = os.path.join(DATA, "meshes")
ALL_WINDOWS = WINDOWS + ("auto",)


def light_files():
    """[(label, path)]: the probes and Blender's bundled HDRIs."""
    files = [(os.path.basename(p), p) for p in sorted(glob.glob(os.path.join(PROBES, "*.hdr")))]
    bundled = bpy.utils.system_resource('DATAFILES', path='studiolights/world')
    files += [(os.path.basename(p), p) for p in sorted(glob.glob(os.path.join(bundled, "*.exr")))]
    return files


def set_world(path):
    image = bpy.data.images.load(path, check_existing=True)
    world = image_world(bpy.context.scene, image, os.path.basename(path))
    # An importance map as fine as the image: a coarser one is unbiased but leaves a small sun
    # (city.exr: 3.5e4 at its peak) so noisy at 64 spp that Cycles' noise hides every window.
    world.cycles.sampling_method = 'MANUAL'
    world.cycles.sample_map_resolution = max(256, image.size[0])


def decimate(obj, vertices):
    if len(obj.data.vertices) <= vertices:
        return
    modifier = obj.modifiers.new("Decimate", 'DECIMATE')
    modifier.ratio = vertices / len(obj.data.vertices)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.modifier_apply(modifier=modifier.name)


def ground_under(obj):
    """A grid under an object's lowest point, an occluder that is not measured."""
    from mathutils import Vector
    corners = np.array([obj.matrix_world @ Vector(c) for c in obj.bound_box])
    size = 3 * float(np.max(corners.max(0) - corners.min(0)))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=16, y_subdivisions=16, size=size,
                                    location=(*corners.mean(0)[:2], corners[:, 2].min()))
    ground = bpy.context.object
    collection = bpy.data.collections.new("Occluders")
    bpy.context.scene.collection.children.link(collection)
    collection.objects.link(ground)
    return collection


def scenes(vertices):
    """(name, measured objects, occluder collection or None), after building each scene."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(REPO, "sample_scenes", "shprt_sample.blend"))
    yield "sample scene", [o for o in bpy.context.scene.objects if o.type == 'MESH' and o.visible_get()], None
    path = os.path.join(MESHES, "stanford-bunny_ajacobson.obj")
    if os.path.exists(path):
        bpy.ops.wm.read_homefile(use_empty=True)
        bunny = import_obj(path)
        decimate(bunny, vertices)
        yield "bunny", [bunny], ground_under(bunny)
    path = os.path.join(MESHES, "armadillo_52k_cgal.off")
    if os.path.exists(path):
        bpy.ops.wm.read_homefile(use_empty=True)
        points, faces = read_off(path)
        armadillo = mesh_from_arrays("Armadillo", y_up_to_z_up(points), faces)
        decimate(armadillo, vertices)
        yield "armadillo", [armadillo], ground_under(armadillo)


def cycles_direct(objects, samples):
    """Per object, (e, 3) E / pi of Cycles' DIFFUSE DIRECT bake, in the domain of its SHPRT_T0 (CORNER for
    flat-shaded objects, so not cycles_settings.bake_vertex_colors, which bakes POINT)."""
    scene = configure_cycles(bpy.context.scene, samples, seed=0, max_bounces=0)
    for other in scene.objects:
        other.select_set(False)
    for obj in objects:
        domain = obj.data.attributes["SHPRT_T0"].domain
        obj.data.color_attributes.active_color = obj.data.color_attributes.new("cycles", 'FLOAT_COLOR', domain)
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    scene.render.bake.target = 'VERTEX_COLORS'
    bpy.ops.object.bake(type='DIFFUSE', pass_filter={'DIRECT'}, target='VERTEX_COLORS')
    values = []
    for obj in objects:
        attribute = obj.data.color_attributes["cycles"]
        rgba = np.empty(len(attribute.data) * 4, np.float32)
        attribute.data.foreach_get("color", rgba)
        values.append(rgba.reshape(-1, 4)[:, :3].astype(np.float64))
        obj.data.color_attributes.remove(attribute)
    return values


def windowed_light(window, transfer, light):
    if window != "auto":
        return apply_window(light, window), None
    width = widest_nonnegative_width(transfer, light)
    return (light if width is None else apply_window(light, "hanning", width)), width


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64, help="Cycles samples per vertex bake (default 64)")
    parser.add_argument("--rays", type=int, default=256, help="shprt rays per vertex (default 256)")
    parser.add_argument("--vertices", type=int, default=4000, help="decimate the bunny and armadillo to about this")
    parser.add_argument("--json")
    args = parser.parse_args()
    lights = light_files()
    rows = []
    for scene_name, objects, occluders in scenes(args.vertices):
        settings = TransferSettings(bands=BANDS, rays=args.rays, seed=0)
        bake_objects(objects, bpy.context.evaluated_depsgraph_get(), settings, occluders)
        transfer = np.concatenate([read_transfer(o.data, BANDS) for o in objects])
        count = transfer.shape[0]
        print(f"{scene_name}: {count:,} baked elements", flush=True)
        for label, path in lights:
            set_world(path)
            light = project_world(bpy.context.scene, BANDS).coefficients
            start = time.perf_counter()
            reference = np.concatenate(cycles_direct(objects, args.samples))
            seconds = time.perf_counter() - start
            mean = float(reference.mean())
            row = {"scene": scene_name, "light": label, "elements": count, "cycles_seconds": seconds}
            for window in ALL_WINDOWS:
                shown, width = windowed_light(window, transfer, light)
                e_over_pi = transfer @ shown / math.pi
                shaded = np.maximum(e_over_pi, 0.0)         # what a shader shows: negative channels clamped
                row[window] = {"negative_share": negative_irradiance_share(transfer, shown),
                               "rms_percent": 100 * float(np.sqrt(np.mean((e_over_pi - reference) ** 2))) / mean,
                               "shown_rms_percent": 100 * float(np.sqrt(np.mean((shaded - reference) ** 2))) / mean,
                               "width": width}
            rows.append(row)
            print("  " + label + ": " + ", ".join(
                f"{w} {100 * row[w]['negative_share']:.2f}% neg, RMS {row[w]['rms_percent']:.1f}%"
                for w in ALL_WINDOWS) + f" (Cycles {seconds:.1f} s)", flush=True)
    print_table(rows, args)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"samples": args.samples, "rays": args.rays, "bands": BANDS, "rows": rows}, f, indent=2)


def print_table(rows, args):
    print(f"\n3 bands, shprt {args.rays} rays, Cycles DIFFUSE DIRECT {args.samples} spp. Per window: share of "
          "elements with negative irradiance in some channel / RMS of E/pi against Cycles / the same with negative "
          "channels clamped at 0 as a shader shows them (RMS as % of Cycles' mean).\n")
    print("| scene | light | " + " | ".join(ALL_WINDOWS) + " | auto width |")
    print("|---|---|" + "---|" * len(ALL_WINDOWS) + "---|")
    for row in rows:
        width = row["auto"]["width"]
        print(f"| {row['scene']} | {row['light']} | " + " | ".join(
            f"{100 * row[w]['negative_share']:.2f}% / {row[w]['rms_percent']:.1f}% / {row[w]['shown_rms_percent']:.1f}%"
            for w in ALL_WINDOWS)
            + f" | {'-' if width is None else f'{width:.2f}'} |")
    for label, pool in (("mean", np.mean), ("worst", np.max)):
        print(f"| **all** | {label} | " + " | ".join(
            f"{100 * pool([r[w]['negative_share'] for r in rows]):.2f}% / {pool([r[w]['rms_percent'] for r in rows]):.1f}%"
            f" / {pool([r[w]['shown_rms_percent'] for r in rows]):.1f}%" for w in ALL_WINDOWS) + " | |")
    wins = {w: sum(min(ALL_WINDOWS, key=lambda v: r[v]["shown_rms_percent"]) == w for r in rows) for w in ALL_WINDOWS}
    print("\nLowest clamped RMS in " + ", ".join(f"{w}: {n} rows" for w, n in wins.items()) + f" of {len(rows)}.")


if __name__ == "__main__":
    main()

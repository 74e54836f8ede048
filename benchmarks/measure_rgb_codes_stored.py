"""Issue 14's RGB codec table from the stored codes: bytes and shaded error of each --rgb-codec.

For each scene (the sample scene under its own world; the armadillo, decimated, standing on an
orange ground under a real light probe), each RGB codec of core/codec/rgb_codecs.py is baked
with --bounces N and a packed method (M2 by default, as `bake --method M2 --rgb-codec C` does),
and then measured from what the bake stored on each mesh: the RGB codes SHPRT_QR*/QG*/QB* (or
SHPRT_QM*) read back and decoded with the layout in mesh["shprt"]["rgb_codec"], against the
float RGB transfer SHPRT_TR*/TG*/TB* of the same bake. Shaded error: RMS over elements and
channels of E_c = sum_k L_k,c T_k,c, decoded against float, in % of the mean E; bytes: the
stored layout's. For scale, the same figure for the direct transfer SHPRT_T* alone (what a
shadow-only bake shows), and for the direct transfer's own codes (SHPRT_D* against SHPRT_T*,
one channel's worth of the method's quantization). The bake is deterministic, so the float RGB transfer is the same in
every codec's bake.

Usage: .venv/bin/python benchmarks/measure_rgb_codes_stored.py [--bounces 2] [--rays 256]
       [--method M2] [--vertices 8000] [--json OUT.json]
"""

import argparse
import json
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import image_world, mesh_from_arrays  # noqa: E402
from mesh_files import read_off, y_up_to_z_up  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.attributes import (read_decoded_rgb_transfer, read_rgb_codes,  # noqa: E402
                                                  read_rgb_transfer, read_transfer)
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.bake.bounces import BounceSettings  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.core.codec.compression import RGB_CODECS, CompressionSettings  # noqa: E402
from shprt_addon.core.codec.rgb_codecs import rgb_codec_from_metadata, rgb_shaded_error  # noqa: E402

SAMPLE = os.path.join(REPO, "sample_scenes", "shprt_sample.blend")
ARMADILLO = os.path.join(REPO, "benchmarks", "data", "meshes", "armadillo_52k_cgal.off")
PROBE = os.path.join(REPO, "benchmarks", "data", "envmaps", "uffizi_256x128.hdr")
ORANGE = (0.75, 0.3, 0.15)


def sample_scene(_args):
    bpy.ops.wm.open_mainfile(filepath=SAMPLE)
    return [o for o in bpy.context.scene.objects if o.type == 'MESH' and o.visible_get()]


def armadillo_scene(args):
    """The armadillo (0.8 grey) decimated to about --vertices, on an orange 32 x 32 ground, under the probe."""
    from mathutils import Vector
    bpy.ops.wm.read_homefile(use_empty=True)
    points, faces = read_off(ARMADILLO)
    armadillo = mesh_from_arrays("Armadillo", y_up_to_z_up(points), faces)
    if len(armadillo.data.vertices) > args.vertices:
        modifier = armadillo.modifiers.new("Decimate", 'DECIMATE')
        modifier.ratio = args.vertices / len(armadillo.data.vertices)
        bpy.context.view_layer.objects.active = armadillo
        bpy.ops.object.modifier_apply(modifier=modifier.name)
    corners = np.array([armadillo.matrix_world @ Vector(c) for c in armadillo.bound_box])
    size = 3 * float(np.max(corners.max(0) - corners.min(0)))
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=32, y_subdivisions=32, size=size,
                                    location=(*corners.mean(0)[:2], corners[:, 2].min()))
    ground = bpy.context.object
    ground.name = "Ground"
    for obj, colour in ((armadillo, (0.8, 0.8, 0.8)), (ground, ORANGE)):
        material = bpy.data.materials.new(obj.name + "_mat")
        material.use_nodes = True
        bsdf = next(n for n in material.node_tree.nodes if n.type == 'BSDF_PRINCIPLED')
        bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
        obj.data.materials.append(material)
    image_world(bpy.context.scene, bpy.data.images.load(PROBE), "probe")
    return [armadillo, ground]


def measure(label, build, args):
    rows = {}
    for codec in RGB_CODECS:
        objects = build(args)
        scene = bpy.context.scene
        light = project_world(scene, 3).coefficients
        start = time.perf_counter()
        bake_objects(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(bands=3, rays=args.rays),
                     compression=CompressionSettings(args.method, rgb_codec=codec), light=light,
                     bounces=BounceSettings(args.bounces))
        seconds = time.perf_counter() - start
        for obj in objects:
            mesh = obj.data
            layout = mesh["shprt"]["rgb_codec"].to_dict()
            decoded = rgb_codec_from_metadata(layout).decode(read_rgb_codes(mesh, layout))
            stored = read_decoded_rgb_transfer(mesh, 3)
            assert np.abs(stored - decoded).max() <= 1e-6 * max(1.0, np.abs(decoded).max())
            rgb = read_rgb_transfer(mesh, 3)
            direct = read_transfer(mesh, 3)
            row = rows.setdefault(obj.name, {"scene": label, "object": obj.name, "elements": int(rgb.shape[0]),
                                             "float_bytes": 3 * 9 * 4,
                                             "direct_only_percent": rgb_shaded_error(
                                                 rgb, np.repeat(direct[:, :, None], 3, axis=2), light),
                                             # The direct transfer's own codes (SHPRT_D*) against SHPRT_T*,
                                             # grey in every channel: the method's floor on one channel.
                                             "direct_codes_percent": rgb_shaded_error(
                                                 np.repeat(direct[:, :, None], 3, axis=2),
                                                 np.repeat(read_transfer(mesh, 3, "SHPRT_D")[:, :, None], 3, axis=2),
                                                 light)})
            row[f"{codec}_bytes"] = int(layout["bytes_per_vertex"])
            row[f"{codec}_percent"] = rgb_shaded_error(rgb, decoded, light)
            row[f"{codec}_bake_seconds"] = seconds
    return list(rows.values())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounces", type=int, default=2)
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--method", default="M2")
    parser.add_argument("--vertices", type=int, default=8000)
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    for label, build in (("sample scene", sample_scene), ("armadillo", armadillo_scene)):
        for row in measure(label, build, args):
            rows.append(row)
            print(json.dumps(row), flush=True)
    print(f"\n| scene, object | elements | direct only | direct {args.method} codes | " + " | ".join(f"{c} ({rows[0][c + '_bytes']} B)"
                                                                  for c in RGB_CODECS) + " |")
    print("|---|---|---|---|" + "---|" * len(RGB_CODECS))
    for row in rows:
        print(f"| {row['scene']}, {row['object']} | {row['elements']:,} | {row['direct_only_percent']:.1f} | "
              f"{row['direct_codes_percent']:.2f} | "
              + " | ".join(f"{row[c + '_percent']:.2f}" for c in RGB_CODECS) + " |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()

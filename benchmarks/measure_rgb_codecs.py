"""Issue 14's RGB codec table: bytes and shaded error of each way to store RGB transfer.

Bakes the bounce test scenes (tests/blender/bounce_scenes.py: the box with a red and a green
wall, the ball on an orange plane, and Suzanne on a plane with a 0.8 grey ground) with
--bounces N under the band-limited SH world, and measures each scheme of
core/codec/rgb_codecs.py on every baked object: shaded RMS error of E_c against the float RGB
transfer, % of the mean E. For scale, the same figure for the float direct transfer (what
a shadow-only bake would show) and for a grey M2 of the channel mean (no colour at all).

Usage: .venv/bin/python benchmarks/measure_rgb_codecs.py [--bounces 2] [--rays 256] [--json OUT.json]
"""

import argparse
import json
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "tests", "blender"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402,F401
import validation_scenes as vs  # noqa: E402
from bake_scenes import bake, reset_blender, transfer_of  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from bounce_scenes import coloured_box, diffuse_material, mesh_on_coloured_plane  # noqa: E402
from world_scenes import environment_world, float_image  # noqa: E402
from shprt_addon.blender.scene.attributes import read_rgb_transfer  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.bake.bounces import BounceSettings  # noqa: E402
from shprt_addon.core.codec.rgb_codecs import RGB_SCHEMES, encode_rgb, rgb_shaded_error  # noqa: E402


def suzanne_scene(scene):
    head, ground = suzanne_on_plane(1, plane_subdivisions=32)
    for obj, colour in ((head, (0.8, 0.8, 0.8)), (ground, (0.75, 0.3, 0.15))):
        obj.data.materials.append(diffuse_material(obj.name + "_mat", colour))
    return [head, ground]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounces", type=int, default=2)
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    for label, build in (("box", lambda s: list(coloured_box(s, segments=24)[:2])),
                         ("plane", lambda s: list(mesh_on_coloured_plane(s, segments=24))),
                         ("suzanne", suzanne_scene)):
        scene = reset_blender()
        objects = build(scene)
        scene = bpy.context.scene
        environment_world(scene, float_image("sh_world", vs.sh_world_pixels()), interpolation='Closest')
        light = project_world(scene, 3).coefficients
        bake(objects, rays=args.rays, bounces=BounceSettings(args.bounces))
        for obj in objects:
            rgb = read_rgb_transfer(obj.data, 3)
            direct = transfer_of(obj.data).astype(np.float64)
            row = {"scene": label, "object": obj.name, "elements": int(rgb.shape[0]),
                   "float_bytes": 3 * 9 * 4,
                   "direct_only_percent": rgb_shaded_error(rgb, np.repeat(direct[:, :, None], 3, axis=2), light)}
            _, grey = encode_rgb(np.repeat(rgb.mean(axis=2, keepdims=True), 3, axis=2), "3x48")
            row["grey_M2_percent"] = rgb_shaded_error(rgb, grey, light)
            for scheme in RGB_SCHEMES:
                size, decoded = encode_rgb(rgb, scheme)
                row[f"{scheme}_bytes"] = size
                row[f"{scheme}_percent"] = rgb_shaded_error(rgb, decoded, light)
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()

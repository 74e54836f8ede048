"""The texel preview's picture for docs/: a Smart-UV sphere and a low-poly cube with a ridged normal map
on a floor, texel-baked and rendered through the texel preview (Cycles), beside nothing else.

Builds the scene, runs ``bake --target texels`` and ``render-preview`` through the command line
(as a user would), and writes docs/texel_preview.png.

Usage: .venv/bin/python benchmarks/texel_preview_figure.py [--out docs/texel_preview.png]
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "tests", "blender"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from texel_scenes import normal_map_material, smart_unwrap, uv_grid, uv_sphere  # noqa: E402
from test_bake_texels_cycles import ridge_normal_map  # noqa: E402
from bake_scenes import cube  # noqa: E402


def build(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    world = bpy.data.worlds.new("sky")
    world.use_nodes = True
    texture = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    texture.image = bpy.data.images.load(os.path.join(REPO, "benchmarks", "data", "envmaps", "grace_256x128.hdr"))
    world.node_tree.links.new(texture.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
    scene.world = world
    uv_grid(scene, "floor", segments=4, size=4.0)
    smart_unwrap(uv_sphere(scene, "ball", segments=32, rings=16, radius=0.6, location=(-0.7, 0, 0.6)))
    box = smart_unwrap(cube(scene, "box", size=0.9, location=(0.8, 0.2, 0.45)))
    image = normal_map_material(box, (0.5, 0.5, 1.0), size=128)
    image.pixels.foreach_set(np.concatenate([ridge_normal_map(128), np.ones((128, 128, 1))], axis=2)
                             .astype(np.float32).ravel())
    image.pack()
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.location, camera.rotation_euler = (0.0, -4.2, 2.6), (math.radians(62), 0, 0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    bpy.ops.wm.save_as_mainfile(filepath=path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=os.path.join(REPO, "docs", "texel_preview.png"))
    args = parser.parse_args()
    folder = tempfile.mkdtemp()
    scene_path, baked = os.path.join(folder, "scene.blend"), os.path.join(folder, "baked.blend")
    build(scene_path)
    run = [sys.executable, "-m", "shprt_addon"]
    subprocess.run(run + ["bake", scene_path, "--objects", "floor,ball,box", "--target", "texels",
                          "--resolution", "256", "--rays", "256", "--save", baked], check=True, cwd=REPO)
    subprocess.run(run + ["render-preview", baked, "--out", os.path.abspath(args.out), "--width", "480",
                          "--samples", "16"], check=True, cwd=REPO)


if __name__ == "__main__":
    main()

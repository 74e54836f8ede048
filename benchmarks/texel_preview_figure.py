"""The texel pictures for docs/: a Smart-UV sphere and a low-poly cube with a ridged normal map on a
floor, texel-baked and shown three ways.

Builds the scene and runs the command line as a user would: ``bake --target texels`` (float) and
``render-preview`` give docs/texel_preview.png (Cycles through the texel preview); with
``--viewer-out``, ``bake --target texels --method M2 --gltf`` and ``render-preview --mode decoded``
give docs/texel_preview_decoded.png (the code maps decoded, Closest), and the glb opened in the
viewer (headless Chromium, the file's camera, texelFetch of the code maps per fragment) gives
docs/texel_viewer.png, at the same size.

Usage: .venv/bin/python benchmarks/texel_preview_figure.py [--out docs/texel_preview.png]
           [--viewer-out docs/texel_viewer.png --decoded-out docs/texel_preview_decoded.png]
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
    parser.add_argument("--viewer-out", help="also bake M2 into a glb and screenshot it in the viewer here")
    parser.add_argument("--decoded-out", help="with --viewer-out: the M2 bake's render-preview --mode decoded here")
    parser.add_argument("--skip-float", action="store_true", help="only the M2 pictures (--out is not rewritten)")
    args = parser.parse_args()
    folder = tempfile.mkdtemp()
    scene_path, baked = os.path.join(folder, "scene.blend"), os.path.join(folder, "baked.blend")
    build(scene_path)
    run = [sys.executable, "-m", "shprt_addon"]
    bake = run + ["bake", scene_path, "--objects", "floor,ball,box", "--target", "texels", "--resolution", "256",
                  "--rays", "256"]
    if not args.skip_float:
        subprocess.run(bake + ["--save", baked], check=True, cwd=REPO)
        subprocess.run(run + ["render-preview", baked, "--out", os.path.abspath(args.out), "--width", str(WIDTH),
                              "--samples", "16"], check=True, cwd=REPO)
    if args.viewer_out:
        packed, glb = os.path.join(folder, "packed.blend"), os.path.join(folder, "packed.glb")
        subprocess.run(bake + ["--method", "M2", "--save", packed, "--gltf", glb], check=True, cwd=REPO)
        if args.decoded_out:
            subprocess.run(run + ["render-preview", packed, "--out", os.path.abspath(args.decoded_out), "--mode",
                                  "decoded", "--width", str(WIDTH), "--samples", "16"], check=True, cwd=REPO)
        viewer_screenshot(folder, os.path.basename(glb), os.path.abspath(args.viewer_out))


#: The pictures' width (the height from the scene's 16:9).
WIDTH, HEIGHT = 480, 270


def viewer_screenshot(folder, glb_name, out):
    """The viewer's picture of folder/glb_name from the file's camera (decoded mode: the code maps)."""
    from viewer_browser import CHROMIUM, ensure_node_modules, run_browser, start_server
    ensure_node_modules()
    url = f"/viewer/index.html?file=/_data/{glb_name}&mode=decoded&ui=0"
    base, server = start_server(folder)
    try:
        results, _ = run_browser(base, [{"kind": "page", "url": url, "width": WIDTH, "height": HEIGHT,
                                         "screenshot": out}], folder, CHROMIUM)
    finally:
        server.shutdown()
    result = results[0]
    if "error" in result or result.get("state") != "ready" or result.get("console"):
        raise SystemExit(f"the viewer did not draw the glb: {result}")
    print("viewer:", "; ".join(result.get("meshes", [])) if isinstance(result.get("meshes"), list) else result)


if __name__ == "__main__":
    main()

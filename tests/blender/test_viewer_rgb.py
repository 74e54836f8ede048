"""The viewer shades RGB transfer per channel (issue 14): E_c / pi = sum_k L_k,c T_k,c / pi from the float
_SHPRT_TR*/TG*/TB* and from the RGB codes (_SHPRT_QR*.. or _SHPRT_QM*), run in WebGL2 (headless Chromium,
SwiftShader) through tests/web/probe.html, against numpy on the glb alone. A wrong channel (R's
transfer shading G, or the grey direct transfer) misses by far more than the tolerance."""

import math
import os

import bpy
import numpy as np
import pytest

from bake_scenes import bake, grid, uv_sphere
from bounce_scenes import diffuse_material
from gltf_files import Glb, export_gltf
from viewer_browser import primitive_attribute, probe_values, run_browser, start_server
from shprt_addon.blender.scene.light_store import store_light
from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.core.codec.compression import RGB_CODECS, CompressionSettings
from shprt_addon.core.codec.rgb_codecs import rgb_codec_from_metadata

pytestmark = pytest.mark.blender

#: As tests/blender/test_viewer_decode.py: float32 rounding of the uniforms and of a 9-term sum, relative
#: to sum_k |L_k,c| m_k,c / pi (m: the largest magnitude a term's operands reach), with a 10x margin.
RELATIVE_TOLERANCE = 1e-5
#: A wrong channel must miss by at least this many tolerances (it misses by thousands here).
WRONG_CHANNEL_FACTOR = 100.0
LIGHT = np.array([[1.2, 0.9, 0.6], [0.3, 0.2, 0.1], [0.6, 0.6, 0.5], [-0.2, 0.1, 0.0], [0.1, 0.05, 0.0],
                  [-0.05, 0.0, 0.1], [0.08, 0.1, 0.0], [0.0, -0.05, 0.02], [0.04, 0.0, -0.03]])
#: The direct method of each codec's bake: M3 gives 3x48 Lloyd-Max tables in all three streams.
CODES = {"3x48": "M3", "3x32": "M4", "48+565": "M2"}
#: (codec, variant, mode): every codec decoded in both variants, its float RGB once, and 3x48's tables
#: read from a texture (the path the viewer takes when they exceed the GPU's vertex uniforms).
CASES = [(codec, variant, "decoded") for codec in RGB_CODECS for variant in ("float", "int")] + \
        [(codec, "float", "float") for codec in RGB_CODECS] + \
        [("3x48", variant, "texture") for variant in ("float", "int")]


def write_glb(path, codec):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    plane = grid(scene, "plane", segments=6, size=4.0)
    plane.data.materials.append(diffuse_material("green", (0.1, 0.8, 0.1)))
    ball = uv_sphere(scene, "ball", segments=16, rings=8, radius=0.5, location=(0, 0, 0.55))
    store_light(scene, LIGHT)
    bake([ball], rays=32, bounces=BounceSettings(2), light=LIGHT,
         compression=CompressionSettings(CODES[codec], rgb_codec=codec))
    assert export_gltf(path) == {'FINISHED'}


@pytest.fixture(scope="module")
def probes(chromium, viewer_modules, addon, gltf_hooks, tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("viewer_rgb"))
    files = {}
    for codec in RGB_CODECS:
        files[codec] = os.path.join(folder, f"rgb_{codec.replace('+', '_')}.glb")
        write_glb(files[codec], codec)
    base, server = start_server(folder)
    try:
        tasks = [{"kind": "probe", "glb": f"/_data/{os.path.basename(files[c])}", "variant": v,
                  "mode": "decoded" if mode == "texture" else mode, "levels": "texture" if mode == "texture" else "auto"}
                 for c, v, mode in CASES]
        results, seconds = run_browser(base, tasks, folder, chromium)
    finally:
        server.shutdown()
    print(f"\nviewer RGB probe: {len(tasks)} read-backs, {seconds:.1f} s")
    return {case: (result, Glb(files[case[0]])) for case, result in zip(CASES, results)}


def ball_transfer(glb, mesh, primitive, mode):
    """((n, 9, 3) RGB transfer the viewer should shade with, (9, 3) magnitude of its terms' operands)."""
    extras = glb.json["meshes"][mesh]["extras"]["shprt"]
    if mode == "float":
        rgb = np.stack([np.concatenate([primitive_attribute(glb, mesh, primitive, f"_SHPRT_{p}{j}") for j in range(3)],
                                       axis=1) for p in ("TR", "TG", "TB")], axis=2).astype(np.float64)
        return rgb, np.abs(rgb).max(axis=0)
    layout = extras["rgb_codes"]
    streams = {}
    for stream, data in layout["streams"].items():
        columns = [primitive_attribute(glb, mesh, primitive, f"_SHPRT_Q{stream}{j}") for j in range(-(-data["bytes"] // 4))]
        streams[stream] = np.concatenate(columns, axis=1)[:, :data["bytes"]].astype(np.uint8)
    codec = rgb_codec_from_metadata(layout)
    # |bias| + step * p <= 3 max |level| for mid-rise / mid-tread; times 48+565's largest colour scale.
    magnitude = np.array([[3 * np.abs(codec.codecs[s].levels[k]).max() for s in codec.codecs] for k in range(9)])
    if codec.colour is not None:
        magnitude = magnitude * np.array([np.abs(q.levels).max() for q in codec.colour])[None, :]
    return codec.decode(streams), np.broadcast_to(magnitude, (9, 3))


def radiance(rgb, light):
    return np.maximum(np.einsum("ekc,kc->ec", rgb, light), 0.0) / math.pi


@pytest.mark.parametrize("codec, variant, mode", CASES, ids=["-".join(c) for c in CASES])
def test_the_viewer_shades_each_channel_with_its_own_transfer(probes, codec, variant, mode):
    result, glb = probes[(codec, variant, mode)]
    assert "error" not in result, result
    light = glb.scene_light()
    balls = [m for m in result["meshes"] if m["name"] == "ball"]
    assert len(balls) == 1, result["meshes"]
    mesh = balls[0]
    assert "problem" not in mesh, mesh
    assert mesh["rgbLevelTexture"] == (mode == "texture")
    if mode != "float":
        assert mesh["rgbDecoder"] and ("shprt_rgb_level(" in mesh["rgbDecoder"]) == (mode == "texture")
    got, alpha = probe_values(mesh)
    assert np.all(alpha == 1.0), (result.get("console", [])[:3], result.get("notices"))
    rgb, magnitude = ball_transfer(glb, mesh["mesh"], mesh["primitive"], "float" if mode == "float" else "decoded")
    want = radiance(rgb, light)
    tolerance = RELATIVE_TOLERANCE * (np.abs(light) * magnitude).sum(axis=0) / math.pi
    error = np.abs(got.astype(np.float64) - want)
    assert np.all(error <= tolerance), (error.max(axis=0), tolerance)
    # Not vacuous: R's transfer in G's place, and the grey direct transfer, are far off.
    swapped = radiance(rgb[:, :, [0, 0, 2]], light)
    assert np.abs(swapped - got).max() > WRONG_CHANNEL_FACTOR * tolerance.max()
    direct = np.concatenate([primitive_attribute(glb, mesh["mesh"], mesh["primitive"], f"_SHPRT_T{j}")
                             for j in range(3)], axis=1).astype(np.float64)
    grey = radiance(np.repeat(direct[:, :, None], 3, axis=2), light)
    assert np.abs(grey - got).max() > WRONG_CHANNEL_FACTOR * tolerance.max()

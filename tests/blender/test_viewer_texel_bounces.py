"""The viewer draws a texel bake with bounces from its RGB code maps (extras.shprt.rgb_codes, maps.rgb_textures):
what WebGL2 (headless Chromium) draws in UV space equals numpy's decode of the same PNGs, E_c = sum_k L_k,c t_k,c.

A plate under a red roof (facing down onto it), texel-baked with one bounce into a 16 x 8 map and
exported (bake --target texels --bounces 1 --gltf). The probe (tests/web/probe.html, as
test_viewer_texels.py) draws the plate in UV space; the expected E_c / pi comes from the glb alone
(fields cut MSB first, t = levels[p], gltf_files.py). The direct maps' E under the same light differs:
a viewer that ignored the RGB maps fails.
"""

import math
import os

import numpy as np
import pytest

from bake_scenes import reset_blender, run_cli, save_blend
from bounce_scenes import diffuse_material
from gltf_files import Glb, decode_by_levels, unpack_fields_msb_first
from texel_scenes import uv_grid
from test_viewer_texels import HEIGHT, LIGHT, OVERSAMPLING, RELATIVE_TOLERANCE, WIDTH, expected_pixels, gpu_pixels
from viewer_browser import png_bytes_rgba, run_browser, start_server

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def rgb_probe(addon, chromium, viewer_modules, tmp_path_factory):
    scene = reset_blender()
    uv_grid(scene, "plate", segments=2)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    roof.data.flip_normals()
    roof.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    folder = str(tmp_path_factory.mktemp("viewer_texel_bounces"))
    blend = save_blend(os.path.join(folder, "scene.blend"))
    glb = os.path.join(folder, "rgb.glb")
    result = run_cli("bake", blend, "--objects", "plate", "--target", "texels", "--resolution", f"{WIDTH}x{HEIGHT}",
                     "--rays", "32", "--bounces", "1", "--gltf", glb)
    assert result.returncode == 0, result
    tasks = [{"kind": "probe", "glb": "/_data/rgb.glb", "variant": variant, "mode": "decoded", "light": LIGHT,
              "levels": "auto"} for variant in ("float", "int")]
    base, server = start_server(folder)
    try:
        results, _ = run_browser(base, tasks, folder, chromium)
    finally:
        server.shutdown()
    out = []
    for result in results:
        assert "error" not in result, result["error"]
        assert not result["console"], result["console"]
        plate = [m for m in result["meshes"] if m["name"] == "plate"]
        assert plate and "problem" not in plate[0], result
        out.append(plate[0])
    return out, Glb(glb)


def expected_rgb_pixels(glb, light):
    """((H', W', 3) E_c / pi of the RGB codes at the probe's pixels, (H', W', 3) its float32 rounding scale)."""
    mesh = next(m for m in glb.json["meshes"] if m["name"] == "plate")
    extras = mesh["extras"]["shprt"]
    maps = extras["maps"]
    light = np.asarray(light, dtype=np.float64)[:9]
    radiance, rounding = [], []
    for c, stream in enumerate("RGB"):
        codec = extras["rgb_codes"]["streams"][stream]
        planes = []
        for index in maps["rgb_textures"][stream]:
            image = glb.json["images"][glb.json["textures"][index]["source"]]
            view = glb.json["bufferViews"][image["bufferView"]]
            start = view.get("byteOffset", 0)
            planes.append(png_bytes_rgba(glb.bin[start:start + view["byteLength"]]))
        code_bytes = np.concatenate(planes, axis=2).reshape(-1, 4 * len(planes))[:, :codec["bytes"]]
        fields = unpack_fields_msb_first(code_bytes, codec["bits"])
        transfer = decode_by_levels(fields, codec["levels"])
        step = np.asarray(codec["step"], dtype=np.float64)
        magnitude = np.where(step > 0, np.abs(np.asarray(codec["bias"], dtype=np.float64)) + step * fields,
                             np.abs(transfer))
        radiance.append(np.maximum(transfer @ light[:, c], 0.0) / math.pi)
        rounding.append(magnitude @ np.abs(light[:, c]) / math.pi)
    rows = np.arange(OVERSAMPLING * maps["height"]) // OVERSAMPLING
    columns = np.arange(OVERSAMPLING * maps["width"]) // OVERSAMPLING
    texel = rows[:, None] * maps["width"] + columns[None, :]
    return np.stack(radiance, axis=1)[texel], np.stack(rounding, axis=1)[texel]


@pytest.mark.parametrize("variant", [0, 1], ids=["float", "int"])
def test_per_fragment_rgb_decode_matches_numpy(rgb_probe, variant):
    results, glb = rgb_probe
    pixels = gpu_pixels(results[variant])
    assert (pixels[..., 3] == 1.0).all()
    expected, rounding = expected_rgb_pixels(glb, LIGHT)
    direct, _ = expected_pixels(glb, LIGHT)
    assert np.abs(expected - direct).max() > 0.02, "the red roof's bounce should show"
    error = np.abs(pixels[..., :3] - expected)
    assert np.all(error <= RELATIVE_TOLERANCE * rounding + 1e-7), (error.max(), np.unravel_index(error.argmax(), error.shape))

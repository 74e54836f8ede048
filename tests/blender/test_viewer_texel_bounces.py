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
from gltf_files import decode_by_levels, unpack_fields_msb_first
from texel_scenes import uv_grid
from test_viewer_texels import (HEIGHT, LIGHT, OVERSAMPLING, RELATIVE_TOLERANCE, WIDTH, expected_pixels, gpu_pixels,
                                probe_plates)
from viewer_browser import png_bytes_rgba

pytestmark = pytest.mark.blender

#: The files: a float bake (its RGB maps as 3x48 codes of M2 fields) and an M2 bake with 48+565 RGB codes
#: (one stream M: the channels' mean and a 5,6,5 colour).
FILES = {"float": [], "565": ["--method", "M2", "--rgb-codec", "48+565"]}
CASES = [("float", "float"), ("float", "int"), ("565", "float"), ("565", "int")]


@pytest.fixture(scope="module")
def rgb_probe(addon, chromium, viewer_modules, tmp_path_factory):
    scene = reset_blender()
    uv_grid(scene, "plate", segments=2)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    roof.data.flip_normals()
    roof.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    folder = str(tmp_path_factory.mktemp("viewer_texel_bounces"))
    blend = save_blend(os.path.join(folder, "scene.blend"))
    glbs = {}
    for name, options in FILES.items():
        glbs[name] = os.path.join(folder, f"{name}.glb")
        result = run_cli("bake", blend, "--objects", "plate", "--target", "texels", "--resolution",
                         f"{WIDTH}x{HEIGHT}", "--rays", "32", "--bounces", "1", *options, "--gltf", glbs[name])
        assert result.returncode == 0, result
    tasks = [{"kind": "probe", "glb": f"/_data/{name}.glb", "variant": variant, "mode": "decoded", "light": LIGHT,
              "levels": "auto"} for name, variant in CASES]
    plates, _, _ = probe_plates(folder, tasks, glbs, CASES, chromium)
    return plates


def stream_codes(glb, maps, stream, byte_count):
    """(texels, bytes) uint8 of one RGB stream's code textures, from their bufferViews (row 0 at v = 0)."""
    planes = []
    for index in maps["rgb_textures"][stream]:
        image = glb.json["images"][glb.json["textures"][index]["source"]]
        view = glb.json["bufferViews"][image["bufferView"]]
        start = view.get("byteOffset", 0)
        planes.append(png_bytes_rgba(glb.bin[start:start + view["byteLength"]]))
    return np.concatenate(planes, axis=2).reshape(-1, 4 * len(planes))[:, :byte_count]


def expected_rgb_pixels(glb, light):
    """((H', W', 3) E_c / pi of the RGB codes at the probe's pixels, (H', W', 3) its float32 rounding scale):
    per stream the fields cut MSB first, t = levels[p]; for 48+565 the mean's nine fields then the colour's
    three, t_c = t_mean * colour levels_c[p_c]."""
    mesh = next(m for m in glb.json["meshes"] if m["name"] == "plate")
    extras = mesh["extras"]["shprt"]
    maps, rgb_codes = extras["maps"], extras["rgb_codes"]
    light = np.asarray(light, dtype=np.float64)[:9]
    if "colour" in rgb_codes:
        codec = rgb_codes["streams"]["M"]
        fields = unpack_fields_msb_first(stream_codes(glb, maps, "M", codec["bytes"]), codec["stream_bits"])
        base = decode_by_levels(fields[:, :9], codec["levels"])
        scales = np.stack([np.asarray(rgb_codes["colour"]["levels"][c], dtype=np.float64)[fields[:, 9 + c]]
                           for c in range(3)], axis=1)
        transfer = base[:, :, None] * scales[:, None, :]
    else:
        transfer = np.stack([decode_by_levels(unpack_fields_msb_first(
            stream_codes(glb, maps, s, rgb_codes["streams"][s]["bytes"]), rgb_codes["streams"][s]["bits"]),
            rgb_codes["streams"][s]["levels"]) for s in "RGB"], axis=2)
    radiance = np.maximum(np.einsum("tkc,kc->tc", transfer, light), 0.0) / math.pi
    # float32 rounding of each term: |t_k,c| |L_k,c| summed, plus the biases' size (the uniform fields'
    # bias + step p form), bounded by twice |t| here.
    rounding = 2.0 * np.einsum("tkc,kc->tc", np.abs(transfer), np.abs(light)) / math.pi + 1e-6
    rows = np.arange(OVERSAMPLING * maps["height"]) // OVERSAMPLING
    columns = np.arange(OVERSAMPLING * maps["width"]) // OVERSAMPLING
    texel = rows[:, None] * maps["width"] + columns[None, :]
    return radiance[texel], rounding[texel]


@pytest.mark.parametrize("case", CASES, ids="-".join)
def test_per_fragment_rgb_decode_matches_numpy(rgb_probe, case):
    result, glb = rgb_probe[case]
    pixels = gpu_pixels(result)
    assert (pixels[..., 3] == 1.0).all()
    expected, rounding = expected_rgb_pixels(glb, LIGHT)
    direct, _ = expected_pixels(glb, LIGHT)
    assert np.abs(expected - direct).max() > 0.02, "the red roof's bounce should show"
    error = np.abs(pixels[..., :3] - expected)
    assert np.all(error <= RELATIVE_TOLERANCE * rounding + 1e-7), (error.max(), np.unravel_index(error.argmax(), error.shape))

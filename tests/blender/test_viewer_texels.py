"""The viewer decodes texel maps per fragment (viewer/shprt.js texelFragmentShader): what WebGL2
(headless Chromium, SwiftShader) draws equals numpy's decode of the same maps.

A plate under a tilted roof (so the transfer varies from texel to texel, and not symmetrically)
is texel-baked into a 16 x 8 map (not square: swapped axes or a flipped v would show) and
exported (``bake --target texels --gltf``). tests/web/probe.html draws the plate in UV space
with the viewer's own texel material into a 32 x 16 float target: pixel (i, j) is the fragment
at glTF UV ((i + 0.5) / 32, (j + 0.5) / 16), which the shader maps to texel (i // 2, j // 2)
and decodes. The expected E / pi comes from the glb alone: the PNGs from their bufferViews
(viewer_browser.read_png's decoder), the fields cut MSB first and t_k = levels[k][p_k]
(gltf_files.py, independent of shprt's codec), E = max(sum_k L_k t_k, 0) with a light given to
the probe. A light upside down (the odd band negated) must not match.
"""

import math
import os

import numpy as np
import pytest

from bake_scenes import reset_blender, run_cli, save_blend
from gltf_files import Glb, decode_by_levels, unpack_fields_msb_first
from texel_scenes import uv_grid
from viewer_browser import png_bytes_rgba, probe_values, read_png, run_browser, start_server

pytestmark = pytest.mark.blender

#: float32 rounding of the uniforms and the 9-term sum, relative to sum_k |L_k| m_k (as test_viewer_decode.py).
RELATIVE_TOLERANCE = 1e-5
WIDTH, HEIGHT, OVERSAMPLING = 16, 8, 2
#: A light with all three bands (glTF frame), brightest from above (+Y): 9 rows of [r, g, b].
LIGHT = [[3.0, 2.8, 2.6], [1.6, 1.5, 1.4], [0.3, 0.2, 0.1], [-0.4, -0.3, -0.2],
         [0.1, 0.1, 0.0], [0.2, 0.1, 0.1], [-0.3, -0.2, -0.2], [0.05, 0.0, 0.1], [0.2, 0.2, 0.1]]
#: The same light upside down: the odd band (l = 1) negated.
WRONG_LIGHT = [[-c for c in row] if k in (1, 2, 3) else row for k, row in enumerate(LIGHT)]
#: (method, decoder variant, light): "right-levels-texture" reads the level tables from a texture, as the
#: viewer does when they exceed the GPU's fragment uniforms (forced here).
CASES = [("M2", "float", "right"), ("M2", "int", "right"), ("float", "float", "right"), ("auto", "int", "right"),
         ("auto", "float", "right-levels-texture"), ("M2", "float", "wrong")]


@pytest.fixture(scope="module")
def texel_probes(addon, chromium, viewer_modules, tmp_path_factory):
    """{case: (probe mesh result, Glb)} from one Chromium run."""
    scene = reset_blender()
    uv_grid(scene, "plate", segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    folder = str(tmp_path_factory.mktemp("viewer_texels"))
    blend = save_blend(os.path.join(folder, "scene.blend"))
    glbs = {}
    for method in {case[0] for case in CASES}:
        glbs[method] = os.path.join(folder, f"{method}.glb")
        options = ["--method", "auto", "--budget", "48"] if method == "auto" else ["--method", method]
        result = run_cli("bake", blend, "--objects", "plate", "--target", "texels", "--resolution",
                         f"{WIDTH}x{HEIGHT}", "--rays", "32", *options, "--gltf", glbs[method])
        assert result.returncode == 0, result
    tasks = [{"kind": "probe", "glb": f"/_data/{method}.glb", "variant": variant, "mode": "decoded",
              "light": WRONG_LIGHT if light == "wrong" else LIGHT,
              "levels": "texture" if light.endswith("levels-texture") else "auto"} for method, variant, light in CASES]
    shot = os.path.join(folder, "viewer_M2.png")
    tasks.append({"kind": "page", "url": "/viewer/index.html?file=/_data/M2.glb&camera=frame&transparent=1&ui=0",
                  "width": 320, "height": 240, "screenshot": shot})
    plates, results, seconds = probe_plates(folder, tasks, glbs, CASES, chromium)
    print(f"\nviewer texel probe: {len(tasks)} read-backs, {seconds:.1f} s")
    return {"page": (results[-1], shot), **plates}


def probe_plates(folder, tasks, glbs, cases, chromium):
    """Run ``tasks`` in one Chromium against a server over ``folder``; the first len(cases) are probes
    of the mesh 'plate', each checked (no error, no console output, a plate without a problem).

    Returns ({case: (the plate's probe result, Glb of glbs[case[0]])}, every result, seconds).
    """
    base, server = start_server(folder)
    try:
        results, seconds = run_browser(base, tasks, folder, chromium)
    finally:
        server.shutdown()
    plates = {}
    for case, result in zip(cases, results):
        assert "error" not in result, result["error"]
        assert not result["console"], result["console"]
        plate = [m for m in result["meshes"] if m["name"] == "plate"]
        assert plate and "problem" not in plate[0], result
        plates[case] = (plate[0], Glb(glbs[case[0]]))
    return plates, results, seconds


def expected_pixels(glb, light):
    """((H', W', 3) E / pi at the probe's pixels, (H', W', 3) its float32 rounding scale), from the glb alone."""
    mesh = next(m for m in glb.json["meshes"] if m["name"] == "plate")
    extras = mesh["extras"]["shprt"]
    maps = extras["maps"]
    planes = []
    for index in maps["textures"]:
        image = glb.json["images"][glb.json["textures"][index]["source"]]
        view = glb.json["bufferViews"][image["bufferView"]]
        start = view.get("byteOffset", 0)
        planes.append(png_bytes_rgba(glb.bin[start:start + view["byteLength"]]))     # (H, W, 4), row 0 at v = 0
    code_bytes = np.concatenate(planes, axis=2).reshape(-1, 4 * len(planes))[:, :maps["bytes_per_texel"]]
    fields = unpack_fields_msb_first(code_bytes, extras["bits"])
    transfer = decode_by_levels(fields, extras["levels"])
    k = transfer.shape[1]
    scale = np.asarray(extras["scale"], dtype=np.float64)
    magnitude = np.where(scale > 0, np.abs(np.asarray(extras["bias"], dtype=np.float64)) + scale * fields, np.abs(transfer))
    light = np.asarray(light, dtype=np.float64)[:k]
    radiance = np.maximum(transfer @ light, 0.0) / math.pi
    rounding = magnitude @ np.abs(light) / math.pi
    # Probe pixel (i, j) samples texel (i // OVERSAMPLING, j // OVERSAMPLING).
    rows = np.arange(OVERSAMPLING * maps["height"]) // OVERSAMPLING
    columns = np.arange(OVERSAMPLING * maps["width"]) // OVERSAMPLING
    texel = rows[:, None] * maps["width"] + columns[None, :]
    return radiance[texel], rounding[texel]


def gpu_pixels(result):
    """(H', W', 4) float32 read-back of the UV-space probe (row 0 at v = 0)."""
    rgb, alpha = probe_values(result)
    return np.concatenate([rgb, alpha[:, None]], axis=1).reshape(result["height"], result["width"], 4)


@pytest.mark.parametrize("case", [c for c in CASES if c[2].startswith("right")], ids="-".join)
def test_per_fragment_decode_matches_numpy(texel_probes, case):
    result, glb = texel_probes[case]
    assert result["texels"] and result["width"] == OVERSAMPLING * WIDTH and result["height"] == OVERSAMPLING * HEIGHT
    assert result["levelTexture"] == case[2].endswith("levels-texture")
    pixels = gpu_pixels(result)
    covered = pixels[..., 3] == 1.0
    # The plate's UV map is the whole square: every pixel centre lies in a triangle.
    assert covered.all(), f"{(~covered).sum()} pixels not drawn"
    expected, rounding = expected_pixels(glb, LIGHT)
    assert np.ptp(expected[..., 0]) > 0.05, "the roof should shade part of the plate"
    error = np.abs(pixels[..., :3] - expected)
    assert np.all(error <= RELATIVE_TOLERANCE * rounding + 1e-7), (error.max(), np.unravel_index(error.argmax(), error.shape))


def test_a_wrong_light_does_not_match(texel_probes):
    result, glb = texel_probes[("M2", "float", "wrong")]
    pixels = gpu_pixels(result)
    expected, rounding = expected_pixels(glb, LIGHT)
    error = np.abs(pixels[..., :3] - expected)
    assert np.mean(error > RELATIVE_TOLERANCE * rounding + 1e-7) > 0.9, error.max()
    # ... while it matches numpy's decode under that same wrong light.
    expected_wrong, rounding_wrong = expected_pixels(glb, WRONG_LIGHT)
    assert np.all(np.abs(pixels[..., :3] - expected_wrong) <= RELATIVE_TOLERANCE * rounding_wrong + 1e-7)


def test_viewer_page_shades_the_texel_mesh(texel_probes):
    """The viewer page itself: the plate listed as decoded per fragment, no console error, drawn lit."""
    result, shot = texel_probes["page"]
    assert "error" not in result, result["error"]
    assert result["state"] == "ready" and not result["console"], result
    assert any(line.startswith("plate: M2 texel maps 16 x 8") and "per fragment" in line for line in result["meshes"]), result
    rgba = read_png(shot)
    covered = rgba[..., 3] == 255
    assert covered.mean() > 0.05 and rgba[..., :3][covered].mean() > 20, (covered.mean(), rgba[..., :3][covered].mean())

"""The viewer's GLSL decode, run in WebGL2 (headless Chromium, SwiftShader), equals numpy's E / pi.

For every method the sample scene is baked and exported (``bake --method M --gltf``);
tests/web/probe.html builds each mesh's material with the viewer's own code
(viewer/prt-three.js: the shipped decoders for M1-M4, text generated from the extras for
auto), draws every vertex as one point into a float render target at the pixel of its
gl_VertexID and reads the pixels back. The expected E / pi comes from the glb alone, through
this suite's own GLB reader and MSB-first field decoder (gltf_files.py): t_k = levels[k][p_k]
in float64, E = sum_k L_k t_k with the file's scenes[0].extras.shprt_light.

Agreement: |GPU - numpy| <= 1e-5 x sum_k |L_k| m_k / pi per vertex and channel (m_k = |t_k|, or
|bias_k| + step_k p_k for a field decoded as bias + step * p), the float32
rounding of the uniforms and of a 9-term sum (with a 10x margin over what SwiftShader shows).
"""

import json
import os

import numpy as np
import pytest

from gltf_files import Glb
from viewer_browser import (FEWER_BANDS, METHODS, expected_radiance, fewer_band_exports, probe_values, run_browser,
                            sample_exports, start_server)

pytestmark = pytest.mark.blender

RELATIVE_TOLERANCE = 1e-5
VARIANTS = ("float", "int")


def probe_cases():
    """(method, variant, mode) read back: every method with both decoder variants, each quantized
    file's float transfer once (the viewer's switch to the float path), and fixed methods with
    fewer bands (their first fields only: decoders generated from the extras)."""
    cases = [(m, v, "decoded") for m in METHODS for v in VARIANTS if m != "float" or v == "float"]
    cases += [(m, v, "decoded") for m in FEWER_BANDS for v in VARIANTS]
    # 'texture': the level tables read from a texture, as the viewer does when they exceed the GPU's
    # vertex uniforms (auto codecs: up to ~1400 levels at 64 bits); forced here, SwiftShader has 4096.
    cases += [(m, v, "texture") for m in ("M3", "auto48") for v in VARIANTS]
    return cases + [(m, "float", "float") for m in METHODS if m != "float"]


@pytest.fixture(scope="module")
def probes(chromium, viewer_modules, samples_folder, tmp_path_factory):
    """{(method, variant, mode): (probe result, Glb)}, one Chromium run for all; and the run's seconds."""
    folder = samples_folder
    exports = dict(sample_exports(folder), **fewer_band_exports(folder))
    base, server = start_server(folder)
    try:
        cases = probe_cases()
        tasks = [{"kind": "probe", "glb": f"/_data/{os.path.basename(exports[m])}", "variant": v,
                  "mode": "decoded" if mode == "texture" else mode, "levels": "texture" if mode == "texture" else "auto"}
                 for m, v, mode in cases]
        results, seconds = run_browser(base, tasks, str(tmp_path_factory.mktemp("probe")), chromium)
    finally:
        server.shutdown()
    print(f"\nviewer probe: {len(tasks)} read-backs in one Chromium run, {seconds:.1f} s")
    return {case: (result, Glb(exports[case[0]])) for case, result in zip(cases, results)}, seconds


def agreement(result, glb, mode):
    """(max abs error, max error / float32 scale, max relative error where |E| > 1% of its max, vertices)."""
    worst_abs = worst_scaled = worst_rel = 0.0
    vertices = 0
    for mesh in result["meshes"]:
        assert "problem" not in mesh, mesh
        got, alpha = probe_values(mesh)
        assert np.all(alpha == 1.0), f"{mesh['name']}: {np.sum(alpha != 1.0)} vertices not drawn"
        want, scale = expected_radiance(glb, mesh["mesh"], mesh["primitive"], mode)
        assert got.shape == want.shape, (mesh["name"], got.shape, want.shape)
        error = np.abs(got.astype(np.float64) - want)
        worst_abs = max(worst_abs, float(error.max()))
        worst_scaled = max(worst_scaled, float((error / np.maximum(scale, 1e-30)).max()))
        big = np.abs(want) > 0.01 * np.abs(want).max()
        worst_rel = max(worst_rel, float((error[big] / np.abs(want[big])).max()))
        vertices += len(got)
    return worst_abs, worst_scaled, worst_rel, vertices


@pytest.mark.parametrize("case", probe_cases(), ids=lambda c: "-".join(c))
def test_webgl_decode_equals_numpy(probes, case, record_property):
    """Every vertex of every mesh: the GPU's E / pi within float32 rounding of numpy's."""
    result, glb = probes[0][case]
    assert "error" not in result, result["error"]
    assert not result["console"], result["console"]
    assert result["notices"] == [], result["notices"]
    method, variant, mode = case
    assert all(m["levelTexture"] == (mode == "texture") for m in result["meshes"]), result["meshes"]
    worst_abs, worst_scaled, worst_rel, vertices = agreement(result, glb, "decoded" if mode == "texture" else mode)
    figures = {"max_abs": worst_abs, "max_error_over_sum_of_terms": worst_scaled, "max_rel": worst_rel,
               "vertices": vertices}
    record_property("agreement", figures)
    print(f"{'-'.join(case)}: {json.dumps(figures)}")
    assert worst_scaled <= RELATIVE_TOLERANCE, figures


@pytest.mark.parametrize("method", [m for m in METHODS if m != "float"] + list(FEWER_BANDS))
def test_decoder_sources(probes, method):
    """M1-M4 run the add-on's shipped files, fetched from shprt_addon/shaders/ (the same text, not a
    copy); auto and fewer bands run text the viewer generated, whose code lines are glsl_decoders.py's
    for the layout."""
    from shprt_addon.core.codec.glsl_decoders import decoder_source, generate_decoder
    for variant in VARIANTS:
        result, glb = probes[0][(method, variant, "decoded")]
        for mesh in result["meshes"]:
            if method in ("M1", "M2", "M3", "M4"):
                assert mesh["source"] == "shipped" and mesh["file"] == f"shprt_{method}_{variant}.glsl", mesh["name"]
                assert mesh["decoder"] == decoder_source(method, variant)
            else:
                assert mesh["source"] == "generated", mesh["name"]
                extras = glb.json["meshes"][mesh["mesh"]]["extras"]["shprt"]
                # Fields with a step decode arithmetically; auto's extras name no single quantizer.
                kinds = [(extras.get("quantizer") or "midrise") if s > 0 else "lloyd-max" for s in extras["scale"]]
                python = generate_decoder({"method": extras["method"], "bits": extras["bits"], "quantizers": kinds},
                                          variant)
                assert code_lines(mesh["decoder"]) == code_lines(python), mesh["name"]


def code_lines(text):
    """The decoder from '#ifndef SHPRT_DECODER' on (the header comments differ by design)."""
    return text[text.index("#ifndef SHPRT_DECODER"):]


def test_texture_levels_are_the_same_decode(probes):
    """With the level tables in a texture the read-back is bit-identical to the uniform array's (M3: a generated
    decoder of the shipped layout; auto48: every field looked up)."""
    for method in ("M3", "auto48"):
        for variant in VARIANTS:
            uniform, _ = probes[0][(method, variant, "decoded")]
            texture, _ = probes[0][(method, variant, "texture")]
            for a, b in zip(uniform["meshes"], texture["meshes"]):
                assert a["rgba"] == b["rgba"], (method, variant, a["name"])
                assert "shprt_level(" in b["decoder"] and "shprt_levels[" not in b["decoder"].split("#ifndef")[1]


def test_probe_is_not_vacuous(probes):
    """The comparison sees a wrong decode: the M3 file read back through its float transfer differs
    from its decoded E / pi by far more than the tolerance (quantization error), and swapping two
    coefficients of the expected values fails too."""
    result, glb = probes[0][("M3", "float", "float")]
    mesh = result["meshes"][1]
    got, _ = probe_values(mesh)
    decoded, scale = expected_radiance(glb, mesh["mesh"], mesh["primitive"], "decoded")
    assert (np.abs(got - decoded) / scale).max() > 100 * RELATIVE_TOLERANCE
    result, glb = probes[0][("M3", "float", "decoded")]
    got, _ = probe_values(result["meshes"][1])
    light = glb.json["scenes"][0]["extras"]["shprt_light"]
    glb.json["scenes"][0]["extras"]["shprt_light"] = [light[0], light[3], light[2], light[1]] + light[4:]
    swapped, scale = expected_radiance(glb, mesh["mesh"], mesh["primitive"], "decoded")
    assert (np.abs(got - swapped) / scale).max() > 100 * RELATIVE_TOLERANCE

"""viewer/shprt.js's arithmetic against the add-on's numpy: SH rotation, decoder generation, extras.

Runs the module's pure functions in node (tests/web/node_checks.mjs; no browser, no
three.js, no node_modules). The browser tests (tests/blender/test_viewer_*.py) check the
same code inside WebGL.
"""

import json
import math
import os
import shutil
import subprocess

import numpy as np
import pytest

from shprt_addon.core.codec import glsl_decoders as gd
from shprt_addon.core.codec.compression import METHOD_BITS, M3_LLOYD_MAX
from shprt_addon.core.sh.rotation import sh_rotation_matrix

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CHECKS = os.path.join(REPO, "tests", "web", "node_checks.mjs")
BLENDER_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@pytest.fixture(scope="module")
def node():
    path = shutil.which("node")
    if path is None:
        pytest.skip("node is not installed: the viewer's JavaScript runs on node here")
    return path


def run(node, tmp_path, request):
    path = tmp_path / "request.json"
    path.write_text(json.dumps(request))
    done = subprocess.run([node, CHECKS, str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q @ np.diag(np.sign(np.diag(r)))
    return q if np.linalg.det(q) > 0 else -q


def test_sh_rotation_equals_numpy(node, tmp_path):
    """shRotationMatrix (12-point exact quadrature) equals sh_rotation_matrix (least squares) to 1e-12
    for random rotations, the glTF axis turn and a half turn; rotateLight is M @ rows."""
    rng = np.random.default_rng(7)
    rotations = [random_rotation(rng) for _ in range(6)] + [BLENDER_TO_GLTF, np.diag([-1.0, 1.0, -1.0])]
    light = rng.normal(size=(9, 3))
    answer = run(node, tmp_path, {"rotations": [r.tolist() for r in rotations],
                                  "lights": [{"light": light.tolist(), "rotation": r.tolist()} for r in rotations]})
    for r, js, rotated in zip(rotations, answer["rotations"], answer["lights"]):
        m = sh_rotation_matrix(r, 3)
        np.testing.assert_allclose(np.array(js), m, atol=1e-12)
        np.testing.assert_allclose(np.array(rotated), m @ light, atol=1e-12)


def test_light_rotation_turns_about_gltf_up(node, tmp_path):
    """lightRotation(azimuth, tilt) = R_y(azimuth) R_x(tilt) (glTF's +Y is up): a light lobe toward +X
    turned by +90 degrees points to -Z; the rotated light's band-1 vector follows the same matrix."""
    answer = run(node, tmp_path, {"light_rotations": [[math.pi / 2, 0.0], [0.3, -0.7]]})
    quarter = np.array(answer["light_rotations"][0])
    np.testing.assert_allclose(quarter @ [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], atol=1e-15)
    a, t = 0.3, -0.7
    ry = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    rx = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    np.testing.assert_allclose(np.array(answer["light_rotations"][1]), ry @ rx, atol=1e-15)
    # A lobe c * (y, z, x) in band 1 (Y1-1 ~ y, Y10 ~ z, Y11 ~ x) toward +X, turned a quarter.
    light = np.zeros((9, 3))
    light[3] = 1.0
    rotated = run(node, tmp_path, {"lights": [{"light": light.tolist(), "rotation": quarter.tolist()}]})["lights"][0]
    np.testing.assert_allclose(np.array(rotated)[:, 0], [0, 0, -1, 0, 0, 0, 0, 0, 0], atol=1e-12)


def test_light_file_from_blender_frame(node, tmp_path):
    """A project-env light (frame 'blender') is turned into glTF's frame like the exporter does;
    frame 'gltf' is kept; an unknown frame is refused with a message."""
    rng = np.random.default_rng(3)
    light = rng.normal(size=(9, 3))
    answer = run(node, tmp_path, {"light_files": [{"frame": "blender", "bands": 3, "coefficients": light.tolist()},
                                                  {"frame": "gltf", "bands": 3, "coefficients": light.tolist()},
                                                  {"frame": "z-down", "bands": 3, "coefficients": light.tolist()}]})
    blender, gltf, odd = answer["light_files"]
    np.testing.assert_allclose(np.array(blender["light"]), sh_rotation_matrix(BLENDER_TO_GLTF, 3) @ light, atol=1e-12)
    np.testing.assert_allclose(np.array(gltf["light"]), light, atol=0)
    assert odd["light"] is None and "z-down" in odd["notice"]


def _layouts():
    """(name, bits, kinds) covering the fixed methods, auto-like mixes and the generator's edge cases."""
    rng = np.random.default_rng(11)
    out = [(m, list(METHOD_BITS[m]), ["lloyd-max" if m == "M3" and k in M3_LLOYD_MAX else "midrise"
                                       for k in range(9)]) for m in METHOD_BITS]
    for i in range(12):
        bits = [int(b) for b in rng.integers(0, 13, size=9)]
        while sum(bits) > 96:
            bits[int(np.argmax(bits))] -= 1
        kinds = [str(rng.choice(["midrise", "midtread", "lloyd-max"])) for _ in bits]
        out.append((f"auto{i}", bits, kinds))
    out += [("edge-zero", [0, 8, 0, 3, 5, 0, 7, 1, 0], ["midrise"] * 9),
            ("edge-12", [12, 12, 12, 12, 12, 12, 12, 12], ["midtread"] * 8),
            ("edge-24", [24, 24, 24, 24], ["lloyd-max", "midrise", "midrise", "lloyd-max"]),
            ("edge-bands2", [8, 6, 6, 6], ["midrise"] * 4), ("edge-one", [5], ["lloyd-max"])]
    return out


def code_lines(text):
    return text[text.index("#ifndef SHPRT_DECODER"):]


def test_generated_decoders_equal_python(node, tmp_path):
    """For every layout and variant, the JavaScript generator writes glsl_decoders.generate_decoder's
    code (from '#ifndef SHPRT_DECODER' on; the headers say who generated them)."""
    layouts = _layouts()
    request = [{"name": n, "bits": b, "kinds": k, "variant": v} for n, b, k in layouts for v in gd.VARIANTS]
    answer = run(node, tmp_path, {"layouts": request})["layouts"]
    for case, js in zip(request, answer):
        if case["variant"] == "float" and max(case["bits"]) > 24:
            continue
        python = gd.generate_decoder({"method": case["name"], "bits": case["bits"], "quantizers": case["kinds"]},
                                     case["variant"])
        assert not isinstance(js, dict), (case, js)
        assert code_lines(js) == code_lines(python), case


def test_shipped_files_read_back(node, tmp_path):
    """parseShippedLayout reads each shipped file's bits and its looked-up fields (M3: p5..p8)."""
    shipped = {f"{m}_{v}": open(path, encoding="utf-8").read() for m, v, path in gd.shipped_shaders()}
    answer = run(node, tmp_path, {"shipped": shipped})["shipped"]
    for name, layout in answer.items():
        method = name.split("_")[0]
        assert layout["bits"] == METHOD_BITS[method], name
        assert layout["table"] == [method == "M3" and k in M3_LLOYD_MAX for k in range(9)], name


def test_extras_checks(node, tmp_path):
    """Unknown format versions and malformed extras get a message naming the problem; a valid M2 and a
    float extras pass; an auto extras' fields with scale 0 are looked up, the rest decode arithmetically."""
    levels = [[0.1 * i for i in range(2 ** b)] for b in METHOD_BITS["M2"]]
    m2 = {"format": 1, "bands": 3, "method": "M2", "frame": "gltf", "quantizer": "midrise",
          "bits": METHOD_BITS["M2"], "levels": levels, "scale": [0.1] * 9, "bias": [0.0] * 9}
    cases = [m2, {"format": 1, "bands": 3, "method": "float", "frame": "gltf"}, dict(m2, format=2),
             dict(m2, format="1"), dict(m2, frame="blender"), dict(m2, bits=[8, 6]), None,
             dict(m2, target="texels", maps={"texcoord": 0, "textures": [0, 1]}),
             dict(m2, target="texels", maps={"texcoord": 0, "width": 16, "height": 8, "textures": [0, 1]}),
             dict(m2, target="texels", maps={"texcoord": 0, "width": 16, "height": 8, "textures": [0]}),
             dict(m2, target="texels")]
    answer = run(node, tmp_path, {"extras": cases, "extras_layouts": [
        dict(m2, method="auto48", scale=[0.1, 0, 0.1, 0, 0.1, 0, 0.1, 0, 0.1])]})
    problems = answer["extras"]
    assert problems[:2] == ["", ""]
    assert "format is 2" in problems[2] and "reads format 1" in problems[2]
    assert 'format is "1"' in problems[3]
    assert "frame" in problems[4]
    assert "bits" in problems[5]
    assert problems[6] == "no extras.shprt"
    # Texel maps are decoded (per fragment) when extras.shprt.maps is complete; else a notice names the key.
    assert "maps.width" in problems[7]
    assert problems[8] == ""
    assert "4 bytes a texel" in problems[9] and "need 6" in problems[9]
    assert "extras.shprt.maps is missing" in problems[10]
    auto = answer["extras_layouts"][0]
    assert auto["table"] == [k % 2 == 1 for k in range(9)] and auto["mismatch"] == ""
    assert len(auto["uniforms"]["shprt_levels"]) == sum(2 ** b for k, b in enumerate(METHOD_BITS["M2"]) if k % 2)


def test_scene_light_toggles(node, tmp_path):
    """The viewer's per-source toggles: the file's total (world + enabled sources x factor) minus
    what a switched-off source gave, plus a switched-on one; a broken entry is left out, named."""
    rng = np.random.default_rng(5)
    world, a, b = (rng.normal(size=(9, 3)) for _ in range(3))
    total = world + 2.0 * a                     # a enabled with factor 2, b disabled in the file
    json_doc = {"scenes": [{"extras": {"shprt_light": total.tolist(), "shprt_light_sources": [
        {"name": "A", "type": "AREA", "enabled": True, "factor": 2.0, "coefficients": a.tolist()},
        {"name": "B", "type": "SUN", "enabled": False, "factor": 1.0, "coefficients": b.tolist()},
        {"name": "bad", "type": "SUN", "coefficients": [[1, 2]]}]}}]}
    answer = run(node, tmp_path, {"light_sources": [{"json": json_doc, "on": [True, False]},
                                                    {"json": json_doc, "on": [False, True]},
                                                    {"json": {"scenes": [{}]}, "on": []}]})
    as_file, swapped, none = answer["light_sources"]
    assert [s["name"] for s in as_file["sources"]] == ["A", "B"]
    assert len(as_file["notices"]) == 1 and "'bad'" in as_file["notices"][0]
    np.testing.assert_allclose(np.array(as_file["light"]), total, atol=1e-12)
    np.testing.assert_allclose(np.array(swapped["light"]), world + b, atol=1e-12)
    assert none["sources"] == [] and none["notices"] == []


def test_a_mesh_with_its_own_light_follows_the_scene_toggles(node, tmp_path):
    """meshes[i].extras.shprt_light (--light-centre object): the mesh's own total; turning a scene
    source off takes the mesh's own projection of it out (not the scene's), a mesh without its own
    light has none (it is shaded with the scene's), and a bad one is a notice naming the mesh."""
    rng = np.random.default_rng(5)
    world, lamp_group, lamp_own = (rng.normal(size=(9, 3)) for _ in range(3))
    source = {"name": "Lamp", "type": "POINT", "enabled": True, "factor": 2.0}
    json_file = {"scenes": [{"extras": {"shprt_light": (world + 2 * lamp_group).tolist(),
                                        "shprt_light_sources": [dict(source, coefficients=lamp_group.tolist())]}}],
                 "meshes": [{"name": "own", "extras": {"shprt_light": (world + 2 * lamp_own).tolist(),
                                                       "shprt_light_sources": [dict(source,
                                                                                    coefficients=lamp_own.tolist())]}},
                            {"name": "plain"}, {"name": "bad", "extras": {"shprt_light": [[1, 2]]}}]}
    answer = run(node, tmp_path, {"mesh_lights": [{"json": json_file, "mesh": 0, "on": [False]},
                                                  {"json": json_file, "mesh": 0, "on": [True]},
                                                  {"json": json_file, "mesh": 1, "on": [True]},
                                                  {"json": json_file, "mesh": 2, "on": [True]}]})["mesh_lights"]
    off, on, plain, bad = answer
    np.testing.assert_allclose(np.array(off["toggled"]), world, atol=1e-12)
    np.testing.assert_allclose(np.array(on["toggled"]), world + 2 * lamp_own, atol=1e-12)
    assert plain["light"] is None and plain["notices"] == []
    assert bad["light"] is None and "mesh 'bad'" in bad["notices"][0]


def stream_functions(text, stream):
    """The lines of shprt_fields_<stream> and shprt_decode_<stream>, from their signatures to their ends."""
    lines, out, inside = text.splitlines(), [], False
    for line in lines:
        if line.startswith(f"void shprt_fields_{stream}(") or line.startswith(f"void shprt_decode_{stream}("):
            inside = True
        if inside:
            out.append(line)
            if line == "}":
                inside = False
    return out


def test_generated_rgb_decoders_equal_python(node, tmp_path):
    """The viewer's RGB decoder (rgbDecoderFor) has glsl_decoders.generate_rgb_decoder's per-stream
    functions, line for line, and rgb_uniform_values' uniforms, for every RGB codec and variant."""
    from shprt_addon.core.codec.compression import RGB_CODECS, CompressionSettings
    from shprt_addon.core.codec.rgb_codecs import design_rgb_codec
    rng = np.random.default_rng(4)
    t = rng.normal(size=(500, 9, 1)) * np.linspace(1, 0.2, 9)[None, :, None] * (1 + 0.3 * rng.uniform(size=(500, 1, 3)))
    cases = [(name, method, variant) for name in RGB_CODECS for method in ("M2", "M3", "M4")
             for variant in gd.VARIANTS]
    metadata = {(n, m): design_rgb_codec(t, n, CompressionSettings(m)).as_metadata() for n, m, _ in cases}
    request = [{"codes": metadata[(n, m)], "variant": v} for n, m, v in cases]
    answer = run(node, tmp_path, {"rgb_decoders": request})["rgb_decoders"]
    for (name, method, variant), js in zip(cases, answer):
        assert "error" not in js, js
        data = metadata[(name, method)]
        python = gd.generate_rgb_decoder(data, variant)
        for stream in data["streams"]:
            assert stream_functions(js["text"], stream) == stream_functions(python, stream), (name, method, stream)
            assert stream_functions(python, stream)
        for key, values in gd.rgb_uniform_values(data).items():
            assert np.allclose(js["uniforms"][key], values, rtol=0, atol=0), (name, method, key)

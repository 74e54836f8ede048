"""The viewer's per-source toggles, in Chromium: a baked file with three scene lights, every
toggle clicked off, draws the same picture as the same file whose light is the world alone."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from gltf_files import Glb
from viewer_browser import read_png, run_browser, start_server, write_glb

pytestmark = [pytest.mark.blender, pytest.mark.slow]

#: The two pictures come from lights that differ by float rounding (total - sources vs world):
#: at most one 8-bit step per channel.
PIXEL_STEPS = 1
#: The file as exported (the lights on) must differ from the world alone by far more.
LIGHTS_ON_DIFFERENCE = 20


def test_toggling_every_source_off_leaves_the_world(chromium, viewer_modules, tmp_path):
    from test_scene_light_sources import build_lamp_blend
    blend = build_lamp_blend(str(tmp_path / "lamps.blend"))
    glb_path = str(tmp_path / "lamps.glb")
    done = subprocess.run([sys.executable, "-m", "shprt_addon", "bake", blend, "--objects", "ball,floor",
                           "--rays", "32", "--gltf", glb_path], cwd=REPO, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    glb = Glb(glb_path)
    extras = glb.json["scenes"][0]["extras"]
    assert len(extras["shprt_light_sources"]) == 3
    world = np.array(extras["shprt_light"]) - sum(np.array(s["coefficients"]) for s in extras["shprt_light_sources"])
    document = json.loads(json.dumps(glb.json))
    document["scenes"][0]["extras"] = {"shprt_light": world.tolist()}
    write_glb(str(tmp_path / "world.glb"), document, glb.bin)
    shots = {name: str(tmp_path / f"{name}.png") for name in ("on", "off", "world")}
    page = "/viewer/index.html?camera=frame&mode=float&transparent=1&file=/_data/"
    off = [{"click": f"#sources label:nth-of-type({i}) input"} for i in (1, 2, 3)] + [{"hide_panel": True}]
    tasks = [{"kind": "page", "url": page + "lamps.glb", "screenshot": shots["on"], "actions": [{"hide_panel": True}]},
             {"kind": "page", "url": page + "lamps.glb", "screenshot": shots["off"], "actions": off},
             {"kind": "page", "url": page + "world.glb", "screenshot": shots["world"],
              "actions": [{"hide_panel": True}]}]
    base, server = start_server(str(tmp_path))
    try:
        results, _ = run_browser(base, tasks, str(tmp_path), chromium)
    finally:
        server.shutdown()
    for result in results:
        assert "error" not in result and result["state"] == "ready", result
    on, off_, alone = (read_png(shots[n]).astype(int) for n in ("on", "off", "world"))
    assert np.abs(off_ - alone).max() <= PIXEL_STEPS
    assert np.abs(on - alone)[..., :3].max() > LIGHTS_ON_DIFFERENCE


#: The GPU's float32 sum against numpy's float64, relative to the sum of the terms' magnitudes
#: (test_viewer_decode.py's RELATIVE_TOLERANCE).
FLOAT32_SUM = 1e-5


def test_a_mesh_with_its_own_light_is_shaded_with_it(chromium, viewer_modules, tmp_path):
    """--light-centre object: each sphere's vertices, read back from the viewer's own shader, are
    E / pi under that mesh's extras.shprt_light, which differs from the scene's by far."""
    from test_object_light_centre import two_spheres_blend
    from viewer_browser import expected_radiance, probe_values
    blend = two_spheres_blend(str(tmp_path / "two.blend"))
    glb_path = str(tmp_path / "two.glb")
    done = subprocess.run([sys.executable, "-m", "shprt_addon", "bake", blend, "--objects", "left,right",
                           "--rays", "32", "--lights", "Lamp", "--light-centre", "object", "--gltf", glb_path],
                          cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    glb = Glb(glb_path)
    base, server = start_server(str(tmp_path))
    try:
        (result,), _ = run_browser(base, [{"kind": "probe", "glb": "/_data/two.glb", "variant": "float",
                                           "mode": "float", "levels": "auto"}], str(tmp_path), chromium)
    finally:
        server.shutdown()
    assert "error" not in result and not result["console"], result
    assert len(result["meshes"]) == 2
    for mesh in result["meshes"]:
        own = np.array(glb.json["meshes"][mesh["mesh"]]["extras"]["shprt_light"])[:9]
        got, alpha = probe_values(mesh)
        assert np.all(alpha == 1.0)
        want, scale = expected_radiance(glb, mesh["mesh"], mesh["primitive"], "float", own)
        assert float((np.abs(got - want) / np.maximum(scale, 1e-30)).max()) <= FLOAT32_SUM, mesh["name"]
        shared, _ = expected_radiance(glb, mesh["mesh"], mesh["primitive"], "float")
        assert np.abs(shared - want).max() > 0.1 * np.abs(want).max()       # not the scene's light

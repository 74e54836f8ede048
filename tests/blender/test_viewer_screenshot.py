"""The viewer's picture of the sample scene against Cycles' render of the SHPRT Preview material.

The sample scene is baked with M2 and saved; that .blend is exported again with its camera
(viewer_browser.export_with_camera: the add-on's hooks, export_cameras) and rendered by
``render-preview --standard-view`` (E / pi x 0.8 through the preview node group, Cycles,
Blender's Standard view: the sRGB curve). The viewer opens the glb with the file's camera at
the render's size, with a transparent page, so the screenshot's alpha is the meshes' coverage.

Over the meshes' interior (full coverage, one pixel in from every edge) the mean colour and
the means of an 8 x 8 grid of blocks must agree: loose enough for rasterisation, Cycles'
pixel filter and the 8-bit rounding, tight enough that a light in the wrong frame, a
flipped band 1 or two swapped coefficients fail (shown below with such light files).
"""

import json
import math
import os
import shutil
import time

import numpy as np
import pytest

from gltf_files import Glb, gltf_to_blender_sh_matrix
from viewer_browser import REPO, camera_export, read_png, run_browser, sample_exports, start_server

pytestmark = pytest.mark.blender

#: Largest |viewer - Cycles| of the mean colour over the meshes (0..255 sRGB units).
MEAN_TOLERANCE = 3.0
#: Largest |viewer - Cycles| of a block mean (8 x 8 grid, blocks at least a quarter covered).
BLOCK_TOLERANCE = 6.0
GRID = 8
WIDTH, HEIGHT = 640, 360
#: Where the screenshots are kept (the README's pictures: SHPRT_VIEWER_SHOTS=docs make viewer-shots).
SHOTS = os.environ.get("SHPRT_VIEWER_SHOTS") or os.path.join(REPO, "out", "viewer-test")


def viewer_url(glb, ui=0, **options):
    query = "&".join([f"file={glb}", f"ui={ui}", "transparent=1"] + [f"{k}={v}" for k, v in options.items()])
    return f"/viewer/index.html?{query}"


def fault_lights(glb):
    """Light files (frame 'gltf') holding deliberately wrong light: Blender-frame coefficients (the frame
    conversion skipped), band 1 negated (a sign error), coefficients 1 and 3 swapped (y and x)."""
    light = glb.scene_light()
    blender = gltf_to_blender_sh_matrix() @ light
    sign = light.copy()
    sign[1:4] *= -1
    swap = light.copy()
    swap[[1, 3]] = swap[[3, 1]]
    return {"frame": blender, "sign": sign, "swap": swap}


def rotated_light(light, degrees):
    """The glTF-frame light turned about glTF's +Y, by shprt's numpy SH rotation (the viewer's azimuth)."""
    from shprt_addon.core.sh.rotation import sh_rotation_matrix
    a = math.radians(degrees)
    r = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    return sh_rotation_matrix(r, 3) @ light


@pytest.fixture(scope="module")
def shots(chromium, viewer_modules, samples_folder, tmp_path_factory):
    """{name: (screenshot path, page result)}, the Cycles render's path, and the browser run's seconds."""
    folder = samples_folder
    exports = sample_exports(folder)
    glb_path, cycles_png = camera_export(folder, exports)
    glb = Glb(glb_path)
    data = f"/_data/{os.path.basename(glb_path)}"
    lights = dict(fault_lights(glb), turned=rotated_light(glb.scene_light(), 60.0))
    for name, rows in lights.items():
        with open(os.path.join(folder, f"light_{name}.json"), "w") as f:
            json.dump({"frame": "gltf", "bands": 3, "coefficients": rows.tolist()}, f)
    pages = {"float": viewer_url(data, mode="float"), "decoded": viewer_url(data, mode="decoded"),
             "decoded_int": viewer_url(data, mode="decoded", variant="int"),
             "azimuth60": viewer_url(data, mode="float", azimuth=60),
             "turned_file": viewer_url(data, mode="float", light="/_data/light_turned.json")}
    pages.update({f"fault_{name}": viewer_url(data, mode="float", light=f"/_data/light_{name}.json")
                  for name in ("frame", "sign", "swap")})
    # The panel used by hand (then hidden, for the screenshot).
    actions = {"ui_variant_int": [{"select": "#variant", "value": "int"}, {"hide_panel": True}],
               "ui_float_azimuth60": [{"select": "#mode", "value": "float"}, {"slide": "#azimuth", "value": 60},
                                      {"hide_panel": True}]}
    for name in actions:
        pages[name] = viewer_url(data, ui=1, mode="decoded")
    out = str(tmp_path_factory.mktemp("shots"))
    tasks = [{"kind": "page", "url": url, "width": WIDTH, "height": HEIGHT, "screenshot": os.path.join(out, f"{name}.png"),
              "actions": actions.get(name, [])} for name, url in pages.items()]
    base, server = start_server(folder)
    try:
        results, seconds = run_browser(base, tasks, out, chromium)
    finally:
        server.shutdown()
    print(f"\nviewer screenshots: {len(tasks)} pages in one Chromium run, {seconds:.1f} s")
    os.makedirs(SHOTS, exist_ok=True)
    shutil.copyfile(os.path.join(out, "float.png"), os.path.join(SHOTS, "viewer_sample.png"))
    shutil.copyfile(cycles_png, os.path.join(SHOTS, "cycles_sample.png"))
    return ({name: (task["screenshot"], result) for name, task, result in zip(pages, tasks, results)},
            cycles_png, seconds)


def interior(alpha):
    """Pixels fully covered whose 8 neighbours are fully covered too."""
    full = alpha == 255
    inner = full.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            inner &= np.roll(np.roll(full, dy, axis=0), dx, axis=1)
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    return inner


def compare(viewer_png, cycles_png):
    """{'mean': max channel |difference| of the means over the interior, 'block': the same over the
    grid's blocks, 'coverage': the interior's fraction of the picture, 'blocks': blocks compared}."""
    viewer, cycles = read_png(viewer_png).astype(np.float64), read_png(cycles_png).astype(np.float64)
    assert viewer.shape[:2] == cycles.shape[:2] == (HEIGHT, WIDTH), (viewer.shape, cycles.shape)
    mask = interior(viewer[..., 3])
    a, b = viewer[..., :3], cycles[..., :3]
    mean = float(np.abs(a[mask].mean(axis=0) - b[mask].mean(axis=0)).max())
    worst, blocks = 0.0, 0
    for i in range(GRID):
        for j in range(GRID):
            rows = slice(i * HEIGHT // GRID, (i + 1) * HEIGHT // GRID)
            cols = slice(j * WIDTH // GRID, (j + 1) * WIDTH // GRID)
            m = mask[rows, cols]
            if m.mean() < 0.25:
                continue
            blocks += 1
            worst = max(worst, float(np.abs(a[rows, cols][m].mean(axis=0) - b[rows, cols][m].mean(axis=0)).max()))
    return {"mean": mean, "block": worst, "coverage": float(mask.mean()), "blocks": blocks}


def page_ok(result):
    assert "error" not in result, result["error"]
    assert result["state"] == "ready", result
    assert not result["console"], result["console"]
    assert not result["noticeVisible"], result["notice"]


@pytest.mark.parametrize("name", ["float", "decoded", "decoded_int"])
def test_viewer_matches_cycles(shots, name, record_property):
    """The viewer's float shading, and its M2-decoded shading (both variants), look like Cycles' render of the
    float preview from the file's camera: mean colour and every 8 x 8 block within the tolerances."""
    pages, cycles_png, _ = shots
    path, result = pages[name]
    page_ok(result)
    figures = compare(path, cycles_png)
    record_property("figures", figures)
    print(f"{name}: {json.dumps(figures)}")
    assert figures["coverage"] > 0.4 and figures["blocks"] >= 30, figures
    assert figures["mean"] <= MEAN_TOLERANCE and figures["block"] <= BLOCK_TOLERANCE, figures


@pytest.mark.parametrize("fault", ["frame", "sign", "swap"])
def test_gross_errors_fail_the_comparison(shots, fault, record_property):
    """The comparison is not vacuous: the same page with the light in Blender's frame (labelled glTF), band 1
    negated, or coefficients 1 and 3 swapped is beyond the block tolerance."""
    pages, cycles_png, _ = shots
    path, result = pages[f"fault_{fault}"]
    page_ok(result)
    figures = compare(path, cycles_png)
    record_property("figures", figures)
    print(f"fault {fault}: {json.dumps(figures)}")
    assert figures["block"] > 2 * BLOCK_TOLERANCE, figures


def test_light_rotation_equals_numpy(shots):
    """The viewer's azimuth slider at 60 degrees (its own SH rotation in JavaScript) draws what the file's light
    turned by numpy's sh_rotation_matrix gives, pixel for pixel within 1/255, and not the unturned picture."""
    pages, _, _ = shots
    for name in ("azimuth60", "turned_file", "float"):
        page_ok(pages[name][1])
    slider, turned, still = (read_png(pages[n][0]).astype(int) for n in ("azimuth60", "turned_file", "float"))
    assert np.abs(slider - turned).max() <= 1
    assert np.abs(slider - still)[..., :3].mean() > 2.0


@pytest.mark.parametrize("name, same_as", [("ui_variant_int", "decoded_int"), ("ui_float_azimuth60", "azimuth60")])
def test_panel_controls(shots, name, same_as):
    """Choosing the integer decoder, the float transfer and a 60 degree light turn on the panel draws what the
    URL parameters for them draw (within 1/255)."""
    pages, _, _ = shots
    page_ok(pages[name][1])
    assert np.abs(read_png(pages[name][0]).astype(int) - read_png(pages[same_as][0]).astype(int)).max() <= 1


def test_screenshots_kept(shots):
    """The float screenshot and the Cycles render are copied to SHOTS (out/viewer-test/ by default)."""
    for name in ("viewer_sample.png", "cycles_sample.png"):
        path = os.path.join(SHOTS, name)
        assert os.path.getsize(path) > 1000 and time.time() - os.path.getmtime(path) < 3600, path
    print(f"screenshots: {SHOTS}/viewer_sample.png, {SHOTS}/cycles_sample.png")

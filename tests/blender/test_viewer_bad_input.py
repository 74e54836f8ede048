"""The viewer on files it cannot shade with PRT: they still display, with a notice saying why.

- A glb Blender exported from the unbaked sample scene (no shprt data at all): drawn with
  its own materials under plain lights, and a notice that the file has no PRT data.
- Every mesh's extras.shprt.format set to 2 (a future version): the same, the notice naming
  the version the file has and the one the viewer reads.
- One mesh with format 2 among good ones: that mesh alone is plain, and named.
- No scenes[0].extras.shprt_light: PRT shading under a white sky (the AO), with a notice.
- Not a glb, or no file at that URL: the page says it could not load it (state 'error').
"""

import json
import os

import numpy as np
import pytest

from gltf_files import Glb
from viewer_browser import plain_export, read_png, run_browser, sample_exports, start_server, write_glb

pytestmark = pytest.mark.blender


def edited(glb, edit):
    document = json.loads(json.dumps(glb.json))
    edit(document)
    return document


def strip_shprt(document):
    for mesh in document["meshes"]:
        mesh.pop("extras", None)
        for primitive in mesh["primitives"]:
            for name in [n for n in primitive["attributes"] if n.startswith("_SHPRT_")]:
                del primitive["attributes"][name]
    document["scenes"][0].pop("extras", None)


def set_format(version, meshes=None):
    def edit(document):
        for i, mesh in enumerate(document["meshes"]):
            if meshes is None or i in meshes:
                mesh["extras"]["shprt"]["format"] = version
    return edit


def drop_light(document):
    document["scenes"][0]["extras"].pop("shprt_light")


@pytest.fixture(scope="module")
def pages(chromium, viewer_modules, samples_folder, tmp_path_factory):
    """{case: (screenshot path, page result)} for the bad files, one Chromium run."""
    folder = samples_folder
    exports = sample_exports(folder)
    bad = os.path.join(folder, "bad")
    os.makedirs(bad, exist_ok=True)
    m2 = Glb(exports["M2"])
    files = {"stripped": edited(m2, strip_shprt), "format2": edited(m2, set_format(2)),
             "mixed": edited(m2, set_format(2, meshes={0})), "nolight": edited(m2, drop_light)}
    for name, document in files.items():
        write_glb(os.path.join(bad, f"{name}.glb"), document, m2.bin)
    with open(os.path.join(bad, "garbage.glb"), "w") as f:
        f.write("this is not a glTF file\n")
    plain = plain_export(folder)
    urls = {name: f"/_data/bad/{name}.glb" for name in files}
    urls.update(plain=f"/_data/{os.path.basename(plain)}", garbage="/_data/bad/garbage.glb",
                missing="/_data/bad/no-such-file.glb")
    out = str(tmp_path_factory.mktemp("bad_shots"))
    tasks = [{"kind": "page", "url": f"/viewer/index.html?file={url}&transparent=1", "width": 640, "height": 360,
              "screenshot": os.path.join(out, f"{name}.png")} for name, url in urls.items()]
    base, server = start_server(folder)
    try:
        results, seconds = run_browser(base, tasks, out, chromium)
    finally:
        server.shutdown()
    print(f"\nviewer bad input: {len(tasks)} pages, {seconds:.1f} s")
    return {name: (task["screenshot"], result) for name, task, result in zip(urls, tasks, results)}


def drawn(path):
    """(fraction of the picture covered by meshes, mean brightness 0..255 of the covered pixels)."""
    rgba = read_png(path).astype(float)
    covered = rgba[..., 3] == 255
    return float(covered.mean()), float(rgba[..., :3][covered].mean()) if covered.any() else 0.0


def assert_plain_display(path, result):
    assert "error" not in result, result["error"]
    assert result["state"] == "ready", result
    coverage, brightness = drawn(path)
    # The panel (top left) covers part of the picture; the ground still fills much of the rest, lit.
    assert coverage > 0.2 and brightness > 40, (coverage, brightness)


@pytest.mark.parametrize("case", ["plain", "stripped"])
def test_file_without_shprt_data_displays_with_notice(pages, case):
    """Blender's plain export of the unbaked scene, and the M2 file with every shprt key removed: the meshes are
    drawn (lit, not black), each listed as plain lighting, and a visible notice says there is no PRT data."""
    path, result = pages[case]
    assert_plain_display(path, result)
    assert result["noticeVisible"] and "no shprt PRT data" in result["notice"], result
    assert "error" not in result["noticeClass"]
    assert result["meshes"] and all(line.endswith("plain lighting") for line in result["meshes"]), result["meshes"]
    assert not result["console"], result["console"]


def test_unknown_format_version_is_named(pages):
    """extras.shprt.format 2: a clear message per mesh (the file's version, the viewer's), plain display."""
    path, result = pages["format2"]
    assert_plain_display(path, result)
    assert result["noticeVisible"], result
    lines = result["notice"].splitlines()
    assert len(lines) == 5 and all("extras.shprt.format is 2" in line and "reads format 1" in line for line in lines), lines
    assert all(line.endswith("plain lighting") for line in result["meshes"])


def test_one_bad_mesh_among_good_ones(pages):
    """Only the mesh with format 2 (the ground, 'Grid') is plain and named; the others are shaded by M2."""
    path, result = pages["mixed"]
    assert_plain_display(path, result)
    assert result["notice"].count("format is 2") == 1 and "'Grid'" in result["notice"], result["notice"]
    assert result["meshes"][0] == "Grid: plain lighting"
    assert all("M2, 6 B/vertex, shipped shprt_M2_float.glsl" in line for line in result["meshes"][1:]), result["meshes"]


def test_missing_light_uses_white_sky(pages):
    """No scenes[0].extras.shprt_light: PRT shading under a uniform white sky, and a notice saying so."""
    path, result = pages["nolight"]
    assert_plain_display(path, result)
    assert "shprt_light" in result["notice"] and "white sky" in result["notice"], result["notice"]
    assert all("M2" in line for line in result["meshes"])


@pytest.mark.parametrize("case", ["garbage", "missing"])
def test_unloadable_file_is_an_error_on_the_page(pages, case):
    """Not a glb, or a URL with no file: state 'error' and a visible error notice naming the file."""
    _, result = pages[case]
    assert result["state"] == "error", result
    assert result["noticeVisible"] and "error" in result["noticeClass"], result
    assert result["notice"].startswith("Could not load /_data/bad/"), result["notice"]

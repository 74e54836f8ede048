"""``python -m shprt_addon project-env``: the JSON it writes, --scene, and bad input.

docs/INTERFACE.md: ``project-env (--hdri IMAGE | --scene FILE.blend) [--bands 3] [--json OUT]``
writes ``{"frame": "blender", "bands": B, "coefficients": [[r, g, b] x B^2], ...}``
(extra keys allowed); bad input exits non-zero with one line on stderr, here
``shprt: error: ...``. Each run is a fresh process (sys.executable, cwd the repo).
"""

import json
import os

import bpy
import numpy as np
import pytest

import world_scenes as ws
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.core.env.projection import project_equirect

pytestmark = pytest.mark.blender

#: The JSON carries Python floats (repr round-trips float64 exactly); the two
#: processes compute the same float64 sums, so only rounding could differ.
ROUNDING = 1e-12


def sky_pixels():
    return (ws.equirect_cap(32, 16, (0.8, -0.48, 0.36), 30.0, 4.0) + 0.1).astype(np.float32)


def write_sky(path, scene):
    """A linear 32-bit EXR of sky_pixels() (save_render, exact)."""
    ws.save_exr(ws.float_image("sky source", sky_pixels(), pack=False), path, scene)
    return path


def read_json(path):
    with open(path) as f:
        return json.load(f)


def check_json(data, bands):
    assert data["frame"] == "blender"
    assert data["bands"] == bands
    coefficients = np.array(data["coefficients"], dtype=np.float64)
    assert coefficients.shape == (bands * bands, 3)
    return coefficients


def assert_cli_error(result, *names):
    """Exit status non-zero and exactly one stderr line besides progress: 'shprt: error: ...' naming ``names``."""
    assert result.returncode != 0, result
    lines = [line for line in result.stderr.strip().splitlines() if not line.startswith("shprt: progress:")]
    assert len(lines) == 1, f"stderr has {len(lines)} lines:\n{result.stderr}"
    assert lines[0].startswith("shprt: error: "), lines[0]
    for name in names:
        assert name in lines[0], f"{name!r} is not named in: {lines[0]}"


def test_hdri_json_has_the_interface_layout_and_values(scene, cli, tmp_path):
    """--hdri, default bands, no window: 9 rows equal to the exact projection of the file's texels."""
    sky = write_sky(str(tmp_path / "sky.exr"), scene)
    out = tmp_path / "out" / "light.json"          # the folder is made
    result = cli("project-env", "--hdri", sky, "--json", out, "--window", "none")
    assert result.returncode == 0, result.stderr
    got = check_json(read_json(out), 3)
    expected = project_equirect(sky_pixels(), 3).coefficients
    assert np.abs(got - expected).max() < ROUNDING * np.abs(expected).max()


def test_bands_option_sets_the_row_count(scene, cli, tmp_path):
    sky = write_sky(str(tmp_path / "sky.exr"), scene)
    out = tmp_path / "light2.json"
    # --window none: the coefficients are compared with the plain projection (at 2 bands this sky's
    # irradiance dips below zero, so the default automatic window would damp band 1).
    result = cli("project-env", "--hdri", sky, "--bands", 2, "--json", out, "--window", "none")
    assert result.returncode == 0, result.stderr
    got = check_json(read_json(out), 2)
    expected = project_equirect(sky_pixels(), 2).coefficients
    assert np.abs(got - expected).max() < ROUNDING * np.abs(expected).max()


def test_scene_option_uses_the_files_world(scene, cli, tmp_path):
    """--scene: the file's world (strength 2, image beside the .blend by a relative path)."""
    write_sky(str(tmp_path / "sky.exr"), scene)
    image = bpy.data.images.load(str(tmp_path / "sky.exr"))
    ws.environment_world(scene, image, strength=2.0)
    expected = project_world(scene, 3).coefficients
    blend = str(tmp_path / "lit.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, relative_remap=True)
    assert image.filepath == "//sky.exr"
    out = tmp_path / "scene.json"
    result = cli("project-env", "--scene", blend, "--json", out)
    assert result.returncode == 0, result.stderr
    got = check_json(read_json(out), 3)
    assert np.abs(got - expected).max() < ROUNDING * np.abs(expected).max()
    np.testing.assert_allclose(got, 2.0 * project_equirect(sky_pixels(), 3).coefficients, rtol=1e-6)


# --------------------------------------------------------------------------- bad input

def test_missing_hdri_is_one_line_and_writes_nothing(cli, tmp_path):
    missing, out = tmp_path / "nope.exr", tmp_path / "never.json"
    result = cli("project-env", "--hdri", missing, "--json", out)
    assert_cli_error(result, f"image file '{missing}' not found")
    assert not out.exists()


def test_missing_blend_is_one_line(cli, tmp_path):
    missing = tmp_path / "nope.blend"
    assert_cli_error(cli("project-env", "--scene", missing), f"blend file '{missing}' not found")


def test_scene_without_world_is_one_line(scene, cli, tmp_path):
    blend = str(tmp_path / "dark.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    assert_cli_error(cli("project-env", "--scene", blend), f"scene '{scene.name}' has no world")


def test_scene_whose_image_is_gone_is_one_line(scene, cli, tmp_path):
    write_sky(str(tmp_path / "sky.exr"), scene)
    ws.environment_world(scene, bpy.data.images.load(str(tmp_path / "sky.exr")))
    blend = str(tmp_path / "stale.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend, relative_remap=True)
    os.remove(tmp_path / "sky.exr")
    assert_cli_error(cli("project-env", "--scene", blend), "image 'sky.exr'", "not found")


def test_hdri_with_nan_texel_is_one_line(scene, cli, tmp_path):
    pixels = sky_pixels()
    pixels[3, 4, 0] = np.nan
    path = str(tmp_path / "nan.exr")
    ws.save_exr(ws.float_image("nan source", pixels, pack=False), path, scene)
    assert_cli_error(cli("project-env", "--hdri", path), "image 'nan.exr'", "NaN or Inf")


@pytest.mark.parametrize("bands", [0, 6])
def test_bands_out_of_range_is_one_line(cli, tmp_path, bands):
    result = cli("project-env", "--hdri", tmp_path / "any.exr", "--bands", bands)
    assert result.returncode != 0                     # this part holds already
    assert_cli_error(result, "bands", str(bands))


def test_no_source_is_one_line(cli):
    assert_cli_error(cli("project-env"), "--hdri", "--scene")


def test_default_auto_window_keeps_the_irradiance_non_negative(scene, cli, tmp_path):
    """At 2 bands this sky's plain projection has negative irradiance somewhere on the sphere (so the test can
    fail); the default window (auto) is the widest Hanning width whose irradiance is non-negative everywhere,
    and the JSON names it."""
    from shprt_addon.core.sh.convolution import apply_window, irradiance_range
    sky = write_sky(str(tmp_path / "sky.exr"), scene)
    out = tmp_path / "auto.json"
    result = cli("project-env", "--hdri", sky, "--bands", 2, "--json", out)
    assert result.returncode == 0, result.stderr
    data = read_json(out)
    plain = project_equirect(sky_pixels(), 2).coefficients
    assert irradiance_range(plain)["negative"]
    assert data["window"] == "auto" and data["window_width"] > 0
    np.testing.assert_allclose(check_json(data, 2), apply_window(plain, "hanning", data["window_width"]), rtol=1e-9)
    assert not irradiance_range(check_json(data, 2))["negative"]

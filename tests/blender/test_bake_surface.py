"""The bake's surface accuracy options through the command line: --surface-error (and --fit)."""

import bpy
import pytest

from bake_scenes import constant_world, cube, grid, read_json, run_cli, save_blend

pytestmark = pytest.mark.blender

RAYS = 32
SURFACE_POINTS = 300
REFERENCE_RAYS = 256


def _cube_on_plane(path):
    grid(bpy.context.scene, "ground", segments=2, size=4.0)       # 9 vertices: coarse under the cube
    cube(bpy.context.scene, "box", size=1.0, location=(0, 0, 0.5))
    constant_world(bpy.context.scene, (1.0, 1.0, 1.0))
    return save_blend(path)


def test_surface_error_is_reported_per_object_and_off_by_default(scene, tmp_path):
    """--surface-error N adds {points, reference_rays, ao_rms, irradiance_rms_percent} per object; the
    coarse ground under a cube has a contact shadow its 9 vertices miss, so its AO error is clearly > 0;
    without the flag there is no such key and the bake's rays do not count the reference's."""
    blend = _cube_on_plane(tmp_path / "scene.blend")
    with_error, without = tmp_path / "with.json", tmp_path / "without.json"
    result = run_cli("bake", blend, "--rays", RAYS, "--report", with_error, "--surface-error", SURFACE_POINTS,
                     "--surface-error-rays", REFERENCE_RAYS)
    assert result.returncode == 0, result
    assert run_cli("bake", blend, "--rays", RAYS, "--report", without).returncode == 0
    report, plain = read_json(with_error), read_json(without)
    assert report["rays"] == plain["rays"]
    by_name = {o["name"]: o["surface_error"] for o in report["objects"]}
    for entry in by_name.values():
        assert set(entry) == {"points", "reference_rays", "ao_rms", "irradiance_rms_percent"}
        assert 0 < entry["points"] <= SURFACE_POINTS and entry["reference_rays"] == REFERENCE_RAYS
        assert entry["irradiance_rms_percent"] is not None        # the world lights the report
    assert by_name["ground"]["ao_rms"] > 0.05
    assert all("surface_error" not in o for o in plain["objects"])


@pytest.mark.parametrize("flags", [("--surface-error", 0), ("--surface-error", 10, "--surface-error-rays", 0)])
def test_bad_surface_error_settings_exit_2_with_one_line(scene, tmp_path, flags):
    blend = _cube_on_plane(tmp_path / "scene.blend")
    result = run_cli("bake", blend, "--report", tmp_path / "r.json", *flags)
    assert result.returncode == 2 and len(result.errors) == 1 and "--surface-error" in result.errors[0], result
    assert not (tmp_path / "r.json").exists()

"""The command line's messages name what they are about (small gaps a sweep found).

--target-error's line printed "method M432" (the budget glued to M4); "every triangle of the
bake has zero area" named no object; ``--hdri FOLDER`` said "not found"; the --rays range
error did not name the flag; ``--objects Box,Box`` was accepted where ``--lights Sun,Sun`` is
refused (that one is in test_bake_bad_input.py). Each runs ``python -m shprt_addon`` as a user would.
"""

import os
import re

import pytest

from bake_scenes import assert_one_error_line, mesh_object, read_json, run_cli, save_blend, small_scene_blend
from world_scenes import constant_world

pytestmark = pytest.mark.blender

RAYS = 4


@pytest.fixture
def small_blend(scene, tmp_path):
    return small_scene_blend(scene, tmp_path / "small.blend", camera=False)


def assert_refused(result, folder, *names):
    """Exit 2, one 'shprt: error:' line naming ``names``, no traceback, no report written."""
    assert_one_error_line(result, *names)
    assert not os.path.exists(os.path.join(folder, "r.json"))


def test_target_error_prints_each_objects_method_as_the_report_names_it(small_blend, tmp_path):
    """A loose target gives a packed method: the line says 'method M4 (32 bits)', the report 'M4'."""
    report = tmp_path / "r.json"
    result = run_cli("bake", small_blend, "--target-error", 5, "--report", report)
    assert result.returncode == 0, result
    objects = read_json(report)["objects"]
    assert any(o["preset"]["method"] != "float" for o in objects), objects     # else the budget never shows
    for entry in objects:
        preset = entry["preset"]
        line = next(line for line in result.stderr.splitlines() if f"'{entry['name']}':" in line)
        said = re.search(r"method (\S+)( \((\d+) bits\))?$", line)
        assert said and said.group(1) == preset["method"], (line, preset["method"])
        if preset["method"] == "M4":
            assert said.group(3) == "32", line


def test_a_bake_of_zero_area_triangles_only_names_the_objects(scene, tmp_path):
    mesh_object(scene, "flat_line", [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    constant_world(scene, (0.5, 0.5, 0.5))
    blend = save_blend(tmp_path / "flat.blend")
    result = run_cli("bake", blend, "--rays", RAYS, "--report", tmp_path / "r.json")
    assert_refused(result, tmp_path, "zero area", "'flat_line'")


@pytest.mark.parametrize("command", ["bake", "project-env"])
def test_an_hdri_that_is_a_folder_is_called_a_folder(small_blend, tmp_path, command):
    folder = tmp_path / "probes"
    folder.mkdir()
    args = (["bake", small_blend, "--rays", RAYS, "--report", tmp_path / "r.json"] if command == "bake"
            else ["project-env", "--json", tmp_path / "r.json"])
    result = run_cli(*args, "--hdri", folder)
    assert_refused(result, tmp_path, str(folder), "is a folder, not an image")
    assert "not found" not in result.errors[0]


@pytest.mark.parametrize("rays", [0, 2 ** 30])
def test_the_rays_range_error_names_the_flag(small_blend, tmp_path, rays):
    result = run_cli("bake", small_blend, "--rays", rays, "--report", tmp_path / "r.json")
    assert_refused(result, tmp_path, "--rays", str(rays))


# --objects with a name twice: test_bake_bad_input.py,
# test_an_object_named_twice_is_refused_by_the_cli_and_baked_once_by_the_api

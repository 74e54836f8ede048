"""The bake CLI's report (docs/INTERFACE.md): its keys and their meaning, with and without a world or --hdri."""

import math
import os
import time

import bpy
import numpy as np
import pytest

from bake_scenes import REPO, cube, grid, read_json, run_cli, save_blend, transfer_of
from world_scenes import constant_world

pytestmark = pytest.mark.blender

HDRI = os.path.join(REPO, "sample_scenes", "courtyard.exr")

#: Rays per vertex of these bakes (the report's total is points x this).
RAYS = 32

#: A constant world of radiance c has L_00 = c Y00 4 pi = 2 sqrt(pi) c and no other
#: coefficient. The light is projected from a float32 image of the world, so
#: allow float32 rounding of a sum over its texels (relative 1e-5) and 1e-5
#: absolute for the coefficients that cancel to zero.
CONSTANT_RTOL = 1e-5
CONSTANT_ATOL = 1e-5

#: The bake of 49 points x 32 rays takes milliseconds; the process around it
#: (importing bpy, reading the file) takes most of a second.
BAKE_SHARE_OF_WALL = 0.5


def _two_object_file(path):
    ground = grid(bpy.context.scene, "ground", segments=4)        # 25 vertices, POINT: 25 points
    cube(bpy.context.scene, "box", size=0.5, location=(0, 0, 1))  # 8 vertices, CORNER: 24 points
    assert ground.data.vertices
    return save_blend(path)


def test_bake_needs_no_world_and_reports_every_key(scene, tmp_path):
    """With scene.world = None the bake succeeds; the report has rays = (sample points summed) x rays as an
    integer (25 + 24 points here: a CORNER-domain cube traces 24), seconds, bands, method 'float', light
    null, and per object name, vertices and seconds; the saved file holds the attributes."""
    assert scene.world is None
    blend = _two_object_file(tmp_path / "noworld.blend")
    report_path, out = tmp_path / "report.json", tmp_path / "out.blend"
    result = run_cli("bake", blend, "--bands", 2, "--rays", RAYS, "--report", report_path, "--save", out)
    assert result.returncode == 0, result
    assert not result.errors
    report = read_json(report_path)
    assert isinstance(report["rays"], int) and report["rays"] == (25 + 24) * RAYS
    assert report["bands"] == 2 and report["method"] == "float"
    assert report["light"] is None
    assert isinstance(report["seconds"], float) and 0 < report["seconds"] < 60
    by_name = {o["name"]: o for o in report["objects"]}
    assert set(by_name) == {"ground", "box"}
    assert by_name["ground"]["vertices"] == 25 and by_name["box"]["vertices"] == 8
    for entry in report["objects"]:
        assert isinstance(entry["seconds"], float) and 0 <= entry["seconds"] <= report["seconds"]
    assert sum(o["sample_points"] for o in report["objects"]) * RAYS == report["rays"]
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    assert bpy.data.objects["ground"].data["shprt"]["bands"] == 2
    assert transfer_of(bpy.data.objects["box"].data, 2).shape == (24, 4)


def test_report_light_equals_project_env_of_the_same_hdri(scene, tmp_path):
    """bake --hdri lights the report with that image: its light is exactly project-env --hdri's coefficients
    (same image, same projection, same floats through JSON), even though the scene has no world."""
    blend = _two_object_file(tmp_path / "hdri.blend")
    report_path, light_path = tmp_path / "report.json", tmp_path / "light.json"
    # --window none on both: the automatic windows differ by design (the bake's looks at its shadowed
    # vertices, project-env's at the unoccluded sphere); the projection itself is what is compared.
    baked = run_cli("bake", blend, "--rays", RAYS, "--hdri", HDRI, "--report", report_path, "--window", "none")
    assert baked.returncode == 0, baked
    projected = run_cli("project-env", "--hdri", HDRI, "--json", light_path, "--window", "none")
    assert projected.returncode == 0, projected
    light = np.array(read_json(report_path)["light"])
    coefficients = np.array(read_json(light_path)["coefficients"])
    assert light.shape == (9, 3)
    np.testing.assert_array_equal(light, coefficients)
    assert light[0].min() > 0


def test_report_light_of_a_constant_world(scene, tmp_path):
    """With a constant world of radiance c the report's light is L_00 = 2 sqrt(pi) c and 0 elsewhere, so
    the report's light comes from the scene's world when there is no --hdri."""
    colour = (0.5, 0.25, 1.0)
    constant_world(scene, colour)
    blend = _two_object_file(tmp_path / "constant.blend")
    report_path = tmp_path / "report.json"
    result = run_cli("bake", blend, "--rays", RAYS, "--report", report_path)
    assert result.returncode == 0, result
    light = np.array(read_json(report_path)["light"])
    expected = np.zeros((9, 3))
    expected[0] = 2 * math.sqrt(math.pi) * np.array(colour)
    np.testing.assert_allclose(light, expected, rtol=CONSTANT_RTOL, atol=CONSTANT_ATOL)


def test_report_seconds_is_the_bake_not_the_file_work(scene, tmp_path):
    """The report's seconds covers the bake itself: for a tiny scene it is far below the process's wall
    time (which includes importing bpy and loading the file), and each object's seconds is within it."""
    blend = _two_object_file(tmp_path / "t.blend")
    report_path = tmp_path / "report.json"
    start = time.perf_counter()
    result = run_cli("bake", blend, "--rays", RAYS, "--report", report_path)
    wall = time.perf_counter() - start
    assert result.returncode == 0, result
    report = read_json(report_path)
    assert report["seconds"] < BAKE_SHARE_OF_WALL * wall
    assert sum(o["seconds"] for o in report["objects"]) <= report["seconds"]

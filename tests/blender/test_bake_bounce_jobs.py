"""A bake with bounces shipped as a job or traced on a cluster equals the one-machine bake, bit for bit.

The job carries every point of the ray scene (the baked ball's and the occluders': a plane
below, a wall that faces away, so rays hit its back); the workers trace the gather's first
pass over ranges of them (the direct transfer and the triangles hit from behind); apply-job,
or the cluster's client, merges them and runs the rest of the gather (back faces, bounces) on
its own machine. Every SHPRT_ attribute (the direct T*, AO, the RGB TR*/TG*/TB*, the codes) must be the
same bytes as `bake --bounces` on one machine; another seed must differ (the check can fail).
"""

import json
import math

import bpy
import numpy as np
import pytest

from bake_scenes import grid, run_cli, snapshot, uv_sphere
from bounce_scenes import diffuse_material
from shprt_addon.core.job.job_file import read_job

pytestmark = pytest.mark.blender

RAYS = 16
#: M2 with bounces: the RGB codes (3x48, the default) travel through the job's settings and are compared too.
FLAGS = ["--objects", "ball", "--rays", RAYS, "--seed", 3, "--bounces", 2, "--method", "M2"]


def _shprt_attributes(path, name="ball"):
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    attributes = snapshot(bpy.data.objects[name].data)["attributes"]
    out = {k: v for k, v in attributes.items() if k.startswith("SHPRT_")}
    assert "SHPRT_TR0" in out and "SHPRT_T0" in out and any(k.startswith("SHPRT_QR") for k in out), sorted(out)
    return out


@pytest.fixture(scope="module")
def bounce_scene(tmp_path_factory, addon):
    """(folder, the saved scene, the one-machine bake's attributes of the ball)."""
    folder = tmp_path_factory.mktemp("bounce_jobs")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    plane = grid(scene, "plane", segments=4, size=4.0)
    plane.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    wall = grid(scene, "wall", segments=2, size=2.0)
    wall.location, wall.rotation_euler = (1.2, 0.0, 1.0), (0.0, math.pi / 2, 0.0)     # facing +X: away
    uv_sphere(scene, "ball", segments=12, rings=6, radius=0.5, location=(0, 0, 0.6))
    path = folder / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    report = folder / "plain.json"
    result = run_cli("bake", path, *FLAGS, "--save", folder / "plain.blend", "--report", report)
    assert result.returncode == 0, result
    assert json.loads(report.read_text())["bounces_done"] == 2
    return folder, path, _shprt_attributes(folder / "plain.blend")


def test_a_bounce_job_traced_in_two_ranges_equals_the_one_machine_bake(bounce_scene):
    folder, path, expected = bounce_scene
    job = folder / "job.npz"
    result = run_cli("bake", path, *FLAGS, "--export-job", job)
    assert result.returncode == 0, result
    data = read_job(str(job))
    assert data.bounces["bounces"] == 2 and data.occluder_points > 0          # the occluders' points travel too
    parts = []
    for k in (2, 1):
        part = folder / f"part{k}.npz"
        result = run_cli("trace", job, "--chunk", f"{k}/2", "--out", part, "--workers", 1)
        assert result.returncode == 0, result
        parts.append(part)
    out, report = folder / "applied.blend", folder / "applied.json"
    result = run_cli("apply-job", path, job, *parts, "--save", out, "--report", report)
    assert result.returncode == 0, result
    assert json.loads(report.read_text())["bounces_done"] == 2
    assert _shprt_attributes(out) == expected


def test_a_bounce_bake_on_a_local_cluster_equals_the_one_machine_bake(bounce_scene):
    folder, path, expected = bounce_scene
    out = folder / "cluster.blend"
    result = run_cli("bake", path, *FLAGS, "--cluster", "local:2", "--save", out, timeout=300)
    assert result.returncode == 0, result
    assert _shprt_attributes(out) == expected


def test_another_seed_differs_and_moved_occluders_are_refused(bounce_scene, tmp_path):
    """The comparison can fail (seed 4 differs); apply-job on a .blend whose occluder moved since the
    export refuses in one line and writes nothing."""
    folder, path, expected = bounce_scene
    other = tmp_path / "other.blend"
    seed = ["--seed" if f == "--seed" else f for f in FLAGS]
    seed[seed.index("--seed") + 1] = 4
    assert run_cli("bake", path, *seed, "--save", other).returncode == 0
    assert _shprt_attributes(other) != expected
    job = tmp_path / "job.npz"
    assert run_cli("bake", path, *FLAGS, "--export-job", job).returncode == 0
    part = tmp_path / "all.npz"
    assert run_cli("trace", job, "--chunk", "1/1", "--out", part).returncode == 0
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    bpy.data.objects["wall"].location.z += 0.5
    moved = tmp_path / "moved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(moved), copy=True)
    result = run_cli("apply-job", moved, job, part, "--save", tmp_path / "out.blend")
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert "occluders" in result.errors[0] and "bounce job" in result.errors[0], result.errors
    assert not (tmp_path / "out.blend").exists()

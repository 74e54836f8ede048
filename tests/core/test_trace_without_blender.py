"""Workers without Blender: ``python -m shprt_addon trace`` with bpy blocked, and ranges that merge
into exactly the rows of one whole bake.

The reference is the core's own whole bake of the job's points (bake_transfer with
first_index 0, one call): the parts of any split, traced by separate processes and
merged in any order, must equal it bit for bit. A different seed must not (the check
can fail).
"""

import os
import random
import subprocess
import sys

import numpy as np
import pytest

from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.core.job.job_file import write_job
from shprt_addon.core.job.parts import merge_parts, read_part, split_ranges
from shprt_addon.farm.trace_range import trace_range
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from job_scenes import small_job

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: Runs the command line as ``python -m shprt_addon`` would, with every Blender module
#: blocked (an ``import bpy`` raises ImportError), and fails if one was imported anyway.
BLOCKED = r"""
import runpy, sys
for name in ("bpy", "mathutils", "bmesh", "gpu", "addon_utils"):
    sys.modules[name] = None
sys.argv = ["shprt_addon"] + sys.argv[1:]
try:
    runpy.run_module("shprt_addon", run_name="__main__", alter_sys=True)
finally:
    leaked = [m for m in ("bpy", "mathutils", "bmesh", "gpu") if sys.modules.get(m) is not None]
    assert not leaked, leaked
"""


def whole_bake(job):
    occluder = EmbreeOccluder(TriangleScene(job.occluder_vertices, job.occluder_triangles))
    return bake_transfer(job.points, job.normals, occluder, TransferSettings(**job.settings["transfer"]))


def trace_blocked(*args):
    return subprocess.run([sys.executable, "-c", BLOCKED, "trace", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=120)


def test_trace_runs_with_bpy_blocked_and_matches_the_whole_bake(tmp_path):
    job = small_job()
    write_job(str(tmp_path / "job.npz"), job)
    parts = []
    for k in (1, 2, 3):
        out = tmp_path / f"part{k}.npz"
        result = trace_blocked(tmp_path / "job.npz", "--chunk", f"{k}/3", "--out", out, "--workers", 1)
        assert result.returncode == 0, result.stderr
        parts.append(read_part(str(out)))
    assert np.array_equal(merge_parts(job, parts[::-1]), whole_bake(job))


def test_trace_refuses_bad_ranges_in_one_line(tmp_path):
    job = small_job()
    write_job(str(tmp_path / "job.npz"), job)
    for flags in (["--range", "9:3"], ["--range", f"{job.point_count}:{job.point_count + 5}"],
                  ["--chunk", "0/4"], ["--chunk", "5/4"]):
        result = trace_blocked(tmp_path / "job.npz", *flags, "--out", tmp_path / "p.npz")
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith("shprt: error: ") and result.stderr.count("\n") == 1, result.stderr
    assert not (tmp_path / "p.npz").exists()


def test_trace_refuses_a_damaged_job_in_one_line(tmp_path):
    write_job(str(tmp_path / "job.npz"), small_job())
    data = (tmp_path / "job.npz").read_bytes()
    (tmp_path / "job.npz").write_bytes(data[:len(data) // 3])
    result = trace_blocked(tmp_path / "job.npz", "--chunk", "1/1", "--out", tmp_path / "p.npz")
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "job.npz" in result.stderr
    assert not (tmp_path / "p.npz").exists()


@pytest.mark.parametrize("sampler", ["fibonacci", "stratified", "sobol"])
@pytest.mark.parametrize("pieces", [1, 2, 3, 7])
def test_ranges_in_any_order_equal_the_whole_bake(sampler, pieces):
    job = small_job(sampler=sampler)
    whole = whole_bake(job)
    parts = [trace_range(job, a, b, workers=1) for a, b in split_ranges(job.point_count, pieces)]
    random.Random(pieces).shuffle(parts)
    assert np.array_equal(merge_parts(job, parts), whole)


def test_a_different_seed_changes_the_rows():
    """The identity above can fail: another seed's job traces other rows."""
    job, other = small_job(seed=3), small_job(seed=4)
    assert not np.array_equal(trace_range(other, 0, other.point_count).rows, whole_bake(job))
    assert whole_bake(job)[:, 0].min() < 0.5 * whole_bake(job)[:, 0].max(), "the box must shadow the ground"


def test_a_blender_command_without_bpy_is_one_line(tmp_path):
    result = subprocess.run([sys.executable, "-c", BLOCKED, "bake", "scene.blend", "--save", str(tmp_path / "x.blend")],
                            cwd=REPO, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "needs Blender" in result.stderr and "trace" in result.stderr

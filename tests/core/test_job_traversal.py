"""A job's traversal (raytrace/traversal.py) reaches its workers: settings["traversal"] builds the
worker's Embree scene with or without the robust flag, a job from before the setting (no key) is
traced watertight, and an unknown name is one line from ``trace``. numpy and embreex only."""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.core.job.job_file import write_job
from shprt_addon.farm.trace_range import WorkerError, job_occluder, job_traversal, trace_range
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder, embree_available
from shprt_addon.raytrace.triangle_scene import TriangleScene
from embree_flags import is_robust
from job_scenes import small_job

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex is not installed")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def with_traversal(job, traversal):
    """The job with settings["traversal"] set (None: removed, as in a job from before the setting)."""
    settings = {k: v for k, v in job.settings.items() if k != "traversal"}
    if traversal is not None:
        settings["traversal"] = traversal
    return dataclasses.replace(job, settings=settings)


@pytest.mark.parametrize("traversal, robust", [(None, True), ("watertight", True), ("fast", False)])
def test_the_worker_traces_with_the_jobs_traversal(traversal, robust):
    job = with_traversal(small_job(), traversal)
    assert job_traversal(job) == (traversal or "watertight")
    occluder = job_occluder(job)
    assert occluder.traversal == job_traversal(job) and is_robust(occluder) == robust


def test_a_fast_jobs_ranges_equal_the_whole_fast_bake():
    """Two ranges of a fast job, merged, are the core's whole bake with a fast occluder, bit for bit."""
    job = with_traversal(small_job(), "fast")
    occluder = EmbreeOccluder(TriangleScene(job.occluder_vertices, job.occluder_triangles), traversal="fast")
    whole = bake_transfer(job.points, job.normals, occluder, TransferSettings(**job.settings["transfer"]))
    half = job.point_count // 2
    rows = np.concatenate([trace_range(job, 0, half, workers=1).rows,
                           trace_range(job, half, job.point_count, workers=1).rows])
    assert np.array_equal(rows, whole)


def test_an_unknown_traversal_in_a_job_is_refused(tmp_path):
    job = with_traversal(small_job(), "bogus")
    with pytest.raises(WorkerError, match="the job's traversal must be one of watertight, fast, got 'bogus'"):
        trace_range(job, 0, 4)
    write_job(str(tmp_path / "job.npz"), job)
    result = subprocess.run([sys.executable, "-m", "shprt_addon", "trace", str(tmp_path / "job.npz"), "--chunk",
                             "1/1", "--out", str(tmp_path / "p.npz")], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2 and result.stderr.count("\n") == 1, result.stderr
    assert "job.npz': the job's traversal must be one of watertight, fast" in result.stderr, result.stderr
    assert not (tmp_path / "p.npz").exists()


def test_a_dask_task_traces_with_the_jobs_traversal():
    """What a Dask worker runs (dask_driver.trace_payload, the job as arrays and JSON) builds the fast scene."""
    from shprt_addon.farm import dask_driver, trace_range as worker
    job = with_traversal(small_job(), "fast")
    payload = dask_driver.job_payload(job)
    start, stop, rows, backend = dask_driver.trace_payload(payload, 0, 8)
    occluder = worker._occluders[payload["content_hash"]]
    assert occluder.traversal == "fast" and not is_robust(occluder)
    assert np.array_equal(rows, trace_range(job, 0, 8, workers=1).rows) and backend == "embree"

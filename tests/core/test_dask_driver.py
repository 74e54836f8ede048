"""Dask distributed as the driver: a job's ranges as tasks on a loopback LocalCluster equal the whole
bake bit for bit, a worker killed mid-bake costs a retry and not the bake, a scheduler that is gone
is a one-line error. Skipped where the optional 'distributed' package is not installed.
"""

import os
import signal
import socket

import numpy as np
import pytest

from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.farm.dask_driver import ClusterError, DaskCluster, parse_cluster
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from job_scenes import small_job

distributed = pytest.importorskip("distributed", reason="--cluster needs the optional 'distributed' package "
                                                         "(requirements-cluster.txt)")

#: Seconds for a refused connection to give up in the test (the CLI waits longer on real networks).
GONE_TIMEOUT = 2.0


def whole_bake(job):
    occluder = EmbreeOccluder(TriangleScene(job.occluder_vertices, job.occluder_triangles))
    return bake_transfer(job.points, job.normals, occluder, TransferSettings(**job.settings["transfer"]))


@pytest.fixture(scope="module")
def loopback_cluster():
    """Two worker processes (one thread each, with nannies that restart a killed worker), loopback only."""
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    yield cluster
    cluster.close()


@pytest.mark.parametrize("text, expected", [("local:2", ("local", 2)), ("tcp://10.0.0.1:8786", ("address", "tcp://10.0.0.1:8786")),
                                            ("tls://farm:8786", ("address", "tls://farm:8786"))])
def test_cluster_addresses(text, expected):
    assert parse_cluster(text) == expected


@pytest.mark.parametrize("text", ["local:0", "local:x", "local", "http://x:1", "8786", "tcp://"])
def test_bad_cluster_addresses_are_refused(text):
    with pytest.raises(ClusterError, match="--cluster"):
        parse_cluster(text)


def test_ranges_as_tasks_equal_the_whole_bake(loopback_cluster):
    job = small_job(rays=64)
    cluster = DaskCluster(loopback_cluster.scheduler_address)
    try:
        seen = []
        rows, backend = cluster.trace(job, progress=lambda done, total: seen.append(done), tasks=7)
    finally:
        cluster.close()
    assert backend == "embree" and np.array_equal(rows, whole_bake(job))
    assert len(seen) == 7 and seen[-1] == job.point_count and seen == sorted(seen)


def _bigger_job():
    """Enough work (points x rays) that tasks are still queued when a worker is killed."""
    from bake_meshes import closed_box, grid
    from shprt_addon.core.job.job_file import BakeJobData
    v, t = grid(size=1.0, n=48)
    bv, bt = closed_box(0.3)
    bv = bv + [0.0, 0.0, 0.5]
    base = small_job(rays=512)
    n = v.shape[0]
    settings = dict(base.settings, objects=[{"name": "Ground", "domain": "POINT", "vertices": n, "elements": n,
                                             "points": n, "degenerate": 0}])
    return BakeJobData(occluder_vertices=np.concatenate([v, bv]), occluder_triangles=np.concatenate([t, bt + n]),
                       points=v, normals=np.tile([0.0, 0.0, 1.0], (n, 1)), element_to_point=np.arange(n),
                       light=base.light, settings=settings)


def test_a_worker_killed_mid_bake_costs_a_retry_not_the_bake(loopback_cluster):
    """SIGKILL one worker process as the first range comes back: its tasks run again elsewhere and the
    rows are still the whole bake's, bit for bit."""
    job = _bigger_job()
    cluster = DaskCluster(loopback_cluster.scheduler_address)
    pids = cluster.client.run(os.getpid)
    assert len(pids) == 2
    victim = sorted(pids.values())[0]
    killed = []

    def kill_once(done, total):
        if not killed:
            os.kill(victim, signal.SIGKILL)
            killed.append(done)

    try:
        rows, _ = cluster.trace(job, progress=kill_once, tasks=40)
        after = cluster.client.run(os.getpid)
    finally:
        cluster.close()
    assert killed and killed[0] < job.point_count, "the kill happened while ranges were outstanding"
    assert victim not in after.values(), "the killed worker is gone (its nanny started a new one)"
    assert np.array_equal(rows, whole_bake(job))


def test_a_scheduler_that_is_gone_is_one_line():
    with socket.socket() as s:            # a loopback port with nobody listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ClusterError) as error:
        DaskCluster(f"tcp://127.0.0.1:{port}", timeout=GONE_TIMEOUT)
    assert "\n" not in str(error.value) and f"127.0.0.1:{port}" in str(error.value)


#: A worker where this package is importable under no name (as for a LocalCluster started by the
#: Blender application, whose add-on is bl_ext.<repo>.shprt): it gets the task by value.
FOREIGN_WORKER = r"""
import pickle, sys
import os
repo = sys.argv[1]
sys.path = [p for p in sys.path if p not in ("", ".") and os.path.abspath(p) != repo]
try:
    import shprt_addon
    raise SystemExit("shprt_addon must not be importable here")
except ImportError:
    pass
function, payload, start, stop = pickle.loads(sys.stdin.buffer.read())
start, stop, rows, backend = function(payload, start, stop)
sys.stdout.buffer.write(pickle.dumps((rows, backend)))
"""


def test_the_task_travels_by_value_to_a_worker_that_cannot_import_the_package(tmp_path):
    import pickle
    import subprocess
    import sys
    from shprt_addon.farm import task_shim
    from shprt_addon.farm.dask_driver import by_value, job_payload
    from distributed.protocol.pickle import dumps
    job = small_job(rays=16)
    message = dumps((by_value(task_shim.trace_on_worker), job_payload(job), 5, 40))     # as Dask sends it
    assert b"_make_function" in message and b"shprt_addon.farm.task_shim" not in message, "sent by value"
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    result = subprocess.run([sys.executable, "-c", FOREIGN_WORKER, repo], input=message, capture_output=True,
                            cwd=str(tmp_path), timeout=120)
    assert result.returncode == 0, result.stderr.decode()
    rows, backend = pickle.loads(result.stdout)
    assert backend == "embree" and np.array_equal(rows, whole_bake(job)[5:40])


def test_separate_scheduler_and_worker_without_the_package_then_the_scheduler_killed(tmp_path):
    """`dask scheduler` and `dask worker` started as a user would, neither able to import this package by
    name: the first ranges come back (the task and the job travel by value); the scheduler SIGKILLed
    mid-bake is then one ClusterError line, promptly."""
    import subprocess
    import sys
    import time
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    folder = os.path.dirname(sys.executable)
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    started = [subprocess.Popen([os.path.join(folder, "dask"), "scheduler", "--host", "127.0.0.1", "--port",
                                 str(port), "--no-dashboard"], cwd=str(tmp_path), env=environment,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(2)
        started.append(subprocess.Popen([os.path.join(folder, "dask"), "worker", f"tcp://127.0.0.1:{port}",
                                         "--nthreads", "1", "--no-dashboard"], cwd=str(tmp_path), env=environment,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        cluster = DaskCluster(f"tcp://127.0.0.1:{port}", timeout=20)
        job = small_job(rays=4096)
        seen = []

        def kill_scheduler(done, total):
            seen.append(done)
            if started[0].poll() is None:
                started[0].kill()

        began = time.perf_counter()
        try:
            with pytest.raises(ClusterError) as error:
                cluster.trace(job, progress=kill_scheduler, tasks=40)
        finally:
            cluster.close()
        assert seen and seen[0] < job.point_count, "a range came back before the scheduler went"
        assert "\n" not in str(error.value) and f"127.0.0.1:{port}" in str(error.value)
        assert time.perf_counter() - began < 30
    finally:
        for process in started:
            if process.poll() is None:
                process.kill()
            process.wait(timeout=30)

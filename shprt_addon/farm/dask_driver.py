"""Dask distributed as the bake's driver: a job's ranges traced as tasks on a cluster. No bpy use.

``bake ... --cluster local:N`` starts a LocalCluster of N worker processes (one
thread each) on this machine; ``--cluster tcp://HOST:PORT`` (or ``tls://``) uses a
running scheduler (``dask scheduler`` / ``dask worker`` started by the user). The
job goes to the workers once (scattered to one, then replicated worker to worker), each range of sample
points is one task, results are gathered as they finish, and the merge puts every
row where the whole bake would have: bit-identical, because every row depends only
on its global point index (core/bake/transfer.py).

A worker that dies costs its running tasks a retry on another worker (the
scheduler reschedules them; ``retries`` covers a task that raised), not the bake.
``distributed`` is an optional dependency (requirements-cluster.txt,
``pip install .[cluster]``); without it --cluster is a one-line error.
Security: Dask's tcp:// is unauthenticated and unencrypted: see docs/DISTRIBUTED.md.
"""

import json
import logging
import math
import os
import threading
import types

import numpy as np

from ..core.bake.transfer import BakeCancelled
from ..core.job.job_file import ARRAY_FIELDS, POINT_ARRAY_PREFIX, BakeJobData
from ..core.job.parts import split_ranges
from . import task_shim

#: Seconds to wait for a scheduler to answer (and for its first worker): a scheduler
#: that is gone should be a prompt one-line error, not a hang.
CONNECT_TIMEOUT = 10.0

#: Rays per task: a task of a few million rays takes about a second on one core,
#: long against Dask's ~1 ms per-task overhead, short enough for progress and for a
#: cheap retry when a worker dies.
RAYS_PER_TASK = 1 << 22

#: At least this many tasks per worker, so the last tasks do not leave workers idle.
TASKS_PER_WORKER = 3

#: A task that raised is tried this many more times (a worker that died is retried by
#: the scheduler itself, up to distributed.scheduler.allowed-failures).
TASK_RETRIES = 2

SCHEMES = ("tcp://", "tls://")


class ClusterError(RuntimeError):
    """--cluster cannot be used as given; one line."""


def parse_cluster(text, setting="--cluster"):
    """('local', N) for 'local:N', ('address', text) for tcp:// or tls://; ClusterError otherwise.

    setting : how the error names where ``text`` came from (the flag, or the panel's setting)."""
    if text.startswith("local:"):
        try:
            count = int(text[len("local:"):])
        except ValueError:
            count = 0
        if count < 1:
            raise ClusterError(f"{setting} {text}: local:N needs a whole number of workers N >= 1")
        return "local", count
    if text.startswith(SCHEMES) and len(text) > len("tcp://"):
        return "address", text
    raise ClusterError(f"{setting} must be local:N, tcp://HOST:PORT or tls://HOST:PORT, got {text!r}")


def _distributed(setting="--cluster"):
    try:
        import distributed
    except ImportError:
        raise ClusterError(f"{setting} needs Dask's 'distributed' package: pip install distributed "
                           "(or pip install .[cluster])") from None
    return distributed


def job_payload(job):
    """What the workers receive once: the job as plain arrays and JSON (no shprt class, so a worker
    that knows this package under another name can read it; task_shim.py), its hash, this package's folder."""
    arrays = {name: getattr(job, name) for name, _, _ in ARRAY_FIELDS}
    arrays.update({POINT_ARRAY_PREFIX + k: v for k, v in job.point_arrays.items()})
    return {"arrays": arrays, "settings": json.dumps(job.settings), "content_hash": job.content_hash,
            "package_dir": os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}


_jobs_lock = threading.Lock()
_jobs = {}          # content hash -> BakeJobData: one per worker process


def trace_payload(payload, start, stop):
    """One task on a worker: (start, stop, rows (stop - start, bands**2) float64, back end name)."""
    from .trace_range import trace_range
    digest = payload["content_hash"]
    with _jobs_lock:
        job = _jobs.get(digest)
        if job is None:
            _jobs.clear()
            settings = json.loads(payload["settings"])
            arrays = payload["arrays"]
            job = BakeJobData(settings=settings,
                              point_arrays={k: arrays[POINT_ARRAY_PREFIX + k] for k in settings["point_arrays"]},
                              **{name: arrays[name] for name, _, _ in ARRAY_FIELDS})
            _jobs[digest] = job
    part = trace_range(job, start, stop, workers=1, job_hash=digest)
    if part.back_hit is not None:            # a bounce job's range also says what it hit from behind
        return start, stop, part.rows, part.backend, part.back_hit
    return start, stop, part.rows, part.backend


def by_value(function):
    """A copy of a self-contained function (builtins and its own imports only) that pickle cannot find
    by name, so Dask falls back to cloudpickle, which sends its code: neither the scheduler (which
    unpickles the task graph) nor the workers need to import this package under this name."""
    copy = types.FunctionType(function.__code__, {"__builtins__": __builtins__}, function.__name__,
                              function.__defaults__)
    copy.__module__ = "__shprt_task__"            # no such module: never pickled by reference
    copy.__qualname__ = function.__qualname__
    return copy


def task_count(job, workers):
    """Ranges for ``workers`` workers: RAYS_PER_TASK rays each, at least TASKS_PER_WORKER per worker."""
    rays = job.point_count * job.settings["transfer"]["rays"]
    return max(TASKS_PER_WORKER * workers, math.ceil(rays / RAYS_PER_TASK))


class DaskCluster:
    """A connection to a Dask cluster (started here for local:N); close() when done."""

    def __init__(self, spec, timeout=CONNECT_TIMEOUT, setting="--cluster"):
        kind, value = parse_cluster(spec, setting)
        distributed = _distributed(setting)
        self.spec, self.local = spec, None
        try:
            if kind == "local":
                self.local = distributed.LocalCluster(n_workers=value, threads_per_worker=1, processes=True,
                                                      host="127.0.0.1", dashboard_address=None,
                                                      silence_logs=logging.ERROR)
                self.client = distributed.Client(self.local, timeout=timeout)
            else:
                self.client = distributed.Client(value, timeout=timeout)
            self.client.wait_for_workers(1, timeout=timeout)
        except (OSError, TimeoutError) as error:
            self.close()
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise ClusterError(f"cannot use the Dask cluster {spec}: {reason}") from None
        except BaseException:
            self.close()
            raise

    def worker_count(self):
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def trace(self, job, progress=None, should_cancel=None, tasks=None):
        """((n, bands**2) float64 rows of every sample point, back end name).

        progress : optional callable(points_done, points_total) as ranges finish;
        should_cancel : optional callable() -> bool, checked as they finish (True cancels
        the remaining tasks and raises BakeCancelled). tasks : how many ranges (default
        from RAYS_PER_TASK and TASKS_PER_WORKER).
        """
        distributed = _distributed()
        count = job.point_count
        width = job.settings["transfer"]["bands"] ** 2
        out = np.empty((count, width), dtype=np.float64)
        self.back_hit = np.zeros(0, np.int64) if job.bounces else None
        if count == 0:
            return out, "none"
        ranges = split_ranges(count, tasks or task_count(job, self.worker_count()))
        payload = job_payload(job)
        digest = payload["content_hash"]
        task = by_value(task_shim.trace_on_worker)
        try:
            # In a list: scatter would take a dict's keys for the futures' keys. Sent to one worker,
            # then copied worker to worker (replicate): the holders double each round, so the
            # client's link carries the job once, not once per machine (docs/DISTRIBUTED.md).
            [shared] = self.client.scatter([payload], hash=False)
            if self.worker_count() > 1:
                self.client.replicate([shared])
            futures = [self.client.submit(task, shared, a, b,
                                          key=f"shprt-trace-{digest[:16]}-{a}-{b}", retries=TASK_RETRIES, pure=False)
                       for a, b in ranges]
            done, backend, back_hits = 0, None, []
            for future in distributed.as_completed(futures):
                start, stop, rows, backend, *back_hit = future.result()
                out[start:stop] = rows
                back_hits += back_hit
                done += stop - start
                future.release()
                if progress is not None:
                    progress(done, count)
                if should_cancel is not None and should_cancel():
                    self.client.cancel(futures)
                    raise BakeCancelled("bake cancelled")
        except (OSError, TimeoutError, distributed.client.FutureCancelledError) as error:
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise ClusterError(f"the Dask cluster {self.spec} failed during the bake: {reason}") from None
        except distributed.KilledWorker as error:
            raise ClusterError(f"the Dask cluster {self.spec} lost every worker that tried a range: {error}") from None
        #: A bounce job's merged back-face hits (sorted ids), else None: read after trace().
        self.back_hit = np.unique(np.concatenate(back_hits + [np.zeros(0, np.int64)])) if job.bounces else None
        return out, backend

    def close(self):
        client = getattr(self, "client", None)
        if client is not None:
            try:
                client.close()
            except Exception:
                pass
        if self.local is not None:
            try:
                self.local.close()
            except Exception:
                pass


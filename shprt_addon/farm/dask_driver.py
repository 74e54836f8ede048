"""Dask distributed as the bake's driver: a job's ranges traced as tasks on a cluster. No bpy use.

``bake ... --cluster local:N`` starts a LocalCluster of N worker processes (one
thread each) on this machine; ``--cluster tcp://HOST:PORT`` (or ``tls://``) uses a
running scheduler (``dask scheduler`` / ``dask worker`` started by the user). The
job goes to the workers once (``scatter(broadcast=True)``), each range of sample
points is one task, results are gathered as they finish, and the merge puts every
row where the whole bake would have: bit-identical, because every row depends only
on its global point index (core/bake/transfer.py).

A worker that dies costs its running tasks a retry on another worker (the
scheduler reschedules them; ``retries`` covers a task that raised), not the bake.
``distributed`` is an optional dependency (requirements-cluster.txt,
``pip install .[cluster]``); without it --cluster is a one-line error.
Security: Dask's tcp:// is unauthenticated and unencrypted: see docs/DISTRIBUTED.md.
"""

import logging
import math

import numpy as np

from ..core.bake.transfer import BakeCancelled
from ..core.job.parts import split_ranges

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


def parse_cluster(text):
    """('local', N) for 'local:N', ('address', text) for tcp:// or tls://; ClusterError otherwise."""
    if text.startswith("local:"):
        try:
            count = int(text[len("local:"):])
        except ValueError:
            count = 0
        if count < 1:
            raise ClusterError(f"--cluster {text}: local:N needs a whole number of workers N >= 1")
        return "local", count
    if text.startswith(SCHEMES) and len(text) > len("tcp://"):
        return "address", text
    raise ClusterError(f"--cluster must be local:N, tcp://HOST:PORT or tls://HOST:PORT, got {text!r}")


def _distributed():
    try:
        import distributed
    except ImportError:
        raise ClusterError("--cluster needs Dask's 'distributed' package: pip install distributed "
                           "(or pip install .[cluster])") from None
    return distributed


def trace_task(job, start, stop):
    """One task on a worker: (start, stop, rows (stop - start, bands**2) float64, back end name)."""
    from .trace_range import trace_range
    part = trace_range(job, start, stop, workers=1)
    return start, stop, part.rows, part.backend


class DaskCluster:
    """A connection to a Dask cluster (started here for local:N); close() when done."""

    def __init__(self, spec, timeout=CONNECT_TIMEOUT):
        kind, value = parse_cluster(spec)
        distributed = _distributed()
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
        if count == 0:
            return out, "none"
        if tasks is None:
            rays = count * job.settings["transfer"]["rays"]
            tasks = max(TASKS_PER_WORKER * self.worker_count(), math.ceil(rays / RAYS_PER_TASK))
        ranges = split_ranges(count, tasks)
        digest = job.content_hash
        try:
            shared = self.client.scatter(job, broadcast=True, hash=False)
            futures = [self.client.submit(trace_task, shared, a, b, key=f"shprt-trace-{digest[:16]}-{a}-{b}",
                                          retries=TASK_RETRIES, pure=False) for a, b in ranges]
            done, backend = 0, None
            for future in distributed.as_completed(futures):
                start, stop, rows, backend = future.result()
                out[start:stop] = rows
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

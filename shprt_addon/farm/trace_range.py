"""Trace one range of a bake job: what a worker does. numpy and embreex only, no bpy.

The worker rebuilds the ray scene from the job's world-space triangles exactly as
the bake does (raytrace/triangle_scene.py is deterministic), then calls the same
core bake_transfer with ``first_index`` = the range's start, so its rows are the
whole bake's rows bit for bit (core/bake/transfer.py).
"""

import threading

from ..core.bake.bounces import trace_gather_direct
from ..core.bake.huge_pages import without_huge_pages_during
from ..core.bake.transfer import TransferSettings, bake_transfer
from ..core.job.parts import Part
from ..raytrace.embree_occluder import EmbreeOccluder, embree_available
from ..raytrace.traversal import DEFAULT_TRAVERSAL, check_traversal
from ..raytrace.triangle_scene import TriangleScene


class WorkerError(RuntimeError):
    """A worker cannot trace (no embreex, a job it cannot read); one line."""


_cache_lock = threading.Lock()
_occluders = {}       # content hash -> occluder: one BVH build per job per worker process


def job_occluder(job, job_hash=None):
    """The Embree occluder of a job's triangles, built once per process and job.

    job_hash : the job's content hash when the caller knows it (hashing a large job
    again for every task would cost a good part of a task)."""
    if not embree_available():
        raise WorkerError("embreex cannot be imported in this Python: a worker needs numpy and embreex "
                          "(pip install embreex, or pip install . in the project)")
    key = job_hash or job.content_hash
    with _cache_lock:
        occluder = _occluders.get(key)
        if occluder is None:
            _occluders.clear()            # one job at a time: a farm node's memory holds one scene
            occluder = EmbreeOccluder(TriangleScene(job.occluder_vertices, job.occluder_triangles),
                                      traversal=job_traversal(job))
            _occluders[key] = occluder
    return occluder


def job_traversal(job):
    """The traversal (raytrace/traversal.py) a job's rays are traced with: its settings' "traversal",
    'watertight' for a job written before the setting existed; WorkerError for a name not in the list."""
    try:
        return check_traversal(job.settings.get("traversal", DEFAULT_TRAVERSAL), "the job's traversal")
    except ValueError as error:
        raise WorkerError(str(error)) from None


def job_settings(job):
    return TransferSettings(**job.settings["transfer"])


@without_huge_pages_during     # as a bake's phases (core/bake/huge_pages.py)
def trace_range(job, start, stop, workers=None, progress=None, should_cancel=None, job_hash=None):
    """Part with the transfer rows (stop - start, bands**2) float64 of the job's points [start, stop).

    A job with bounces: the gather's first pass (core/bake/bounces.py trace_gather_direct: the
    intersect query), whose part also holds the triangles its rays hit from behind."""
    job_hash = job_hash or job.content_hash
    occluder = job_occluder(job, job_hash)
    extra = {name: array[start:stop] for name, array in job.point_arrays.items()}
    if job.bounces:
        rows, back_hit = trace_gather_direct(job.points[start:stop], job.normals[start:stop], occluder,
                                             job_settings(job), first_index=start, geometry=extra, workers=workers,
                                             should_cancel=should_cancel)
        if progress is not None:
            progress(stop - start, stop - start)
        return Part(job_hash, start, stop, rows, occluder.name, back_hit=back_hit)
    rows = bake_transfer(job.points[start:stop], job.normals[start:stop], occluder, job_settings(job),
                         first_index=start, workers=workers, progress=progress, should_cancel=should_cancel,
                         **extra)
    return Part(job_hash, start, stop, rows, occluder.name)

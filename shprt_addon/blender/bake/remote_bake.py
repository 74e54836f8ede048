"""Bakes whose rays are traced elsewhere: a job file for a farm, rows from a cluster or from parts.

The scene is read as for any bake (BakeJob, but with no ray structure: backend
'none'), its tracing is described as a core BakeJobData (job_export.py), and the
traced rows come back through BakeJob.run_traced, which denoises, windows,
compresses and stages the writes exactly as a local bake does; finish() writes every
mesh or none.
"""

from ...core.bake.transfer import BakeCancelled
from ...farm.dask_driver import DaskCluster, parse_cluster
from ...raytrace.traversal import DEFAULT_TRAVERSAL
from .bake_job import BakeJob
from .job_export import check_matches, job_data


class SceneReading:
    """How a bake reads its scene and treats its rows (kept in the job, so apply-job does the same).

    occluders : a collection or None; occluder_scope : 'scene' or 'group'; the repairs;
    window, denoise : as BakeJob; lights, hdri : the bake's light flags (recorded only);
    stage : optional callable(text), the command line's progress; traversal : how Embree tests
    triangles (raytrace/traversal.py), for the workers and for a bounce gather run here.
    """

    def __init__(self, occluders=None, occluder_scope="scene", make_single_user=False, apply_modifiers=False,
                 window=None, denoise=False, stage=None, lights="all", hdri=None, bounces=None, albedo=None,
                 traversal=DEFAULT_TRAVERSAL):
        self.occluders, self.occluder_scope = occluders, occluder_scope
        self.make_single_user, self.apply_modifiers = make_single_user, apply_modifiers
        self.window, self.denoise, self.stage = window, denoise, stage
        self.lights, self.hdri = lights, hdri
        #: core BounceSettings and the --albedo override: a job with bounces (job_export.job_data).
        self.bounces, self.albedo = bounces, albedo
        self.traversal = traversal

    def prepare(self, objects, depsgraph, settings, compression, light, trace_here=False):
        """The BakeJob. With bounces and ``trace_here`` (where the rows come back: apply-job, the
        cluster's client) it gets a ray scene: the gather after the first pass runs on it."""
        with_bounces = self.bounces is not None and self.bounces.bounces > 0
        return BakeJob(objects, depsgraph, settings, self.occluders, self.make_single_user, self.apply_modifiers,
                       backend="auto" if with_bounces and trace_here else "none", compression=compression,
                       light=light, occluder_scope=self.occluder_scope, window=self.window, stage=self.stage,
                       denoise=self.denoise, bounces=self.bounces, albedo=self.albedo, traversal=self.traversal)

    def describe(self, job, light, light_source):
        return job_data(job, light, light_source, {
            "occluders": self.occluders.name if self.occluders else None, "occluder_scope": self.occluder_scope,
            "make_single_user": bool(self.make_single_user), "apply_modifiers": bool(self.apply_modifiers),
            "window": self.window, "denoise": bool(self.denoise), "lights": self.lights, "hdri": self.hdri})


def export_job(reading, objects, depsgraph, settings, compression=None, light=None, light_source=None):
    """(BakeJobData, notes) of a bake, changing nothing in the scene (repairs are discarded)."""
    job = reading.prepare(objects, depsgraph, settings, compression, light)
    try:
        return reading.describe(job, light, light_source), job.notes
    finally:
        job.discard()


def apply_rows(job, data, blend):
    """BakeInputError unless the prepared ``job`` (read from ``blend``) is the one ``data`` was made from."""
    check_matches(job, data, blend)


class ClusterBake:
    """A vertex bake whose rays a Dask cluster traces, in BakeJob's three phases (the panel's Cluster
    setting; the command line's --cluster takes the same path: prepare, describe, trace, run_traced).

    The constructor (main thread) reads the scene as ``reading`` says; ``run`` (any thread: no bpy)
    connects to ``spec`` (farm/dask_driver.py: 'local:N', 'tcp://HOST:PORT' or 'tls://HOST:PORT'),
    traces every range with ``progress`` and ``should_cancel`` as a local run does, closes the
    connection and compresses the rows; ``finish`` writes every mesh or none; ``discard`` undoes
    the repairs. ``setting`` names ``spec`` in errors (ClusterError, one line).
    """

    def __init__(self, spec, reading, objects, depsgraph, settings, compression=None, light=None,
                 light_source=None, setting="--cluster"):
        parse_cluster(spec, setting)          # a malformed address is refused before the scene is read
        self.spec, self.setting = spec, setting
        self.job = reading.prepare(objects, depsgraph, settings, compression, light, trace_here=True)
        try:
            self.data = reading.describe(self.job, light, light_source)
        except BaseException:
            self.job.discard()
            raise
        self.targets, self.notes, self.total_points = self.job.targets, self.job.notes, self.job.total_points

    @property
    def rays(self):
        return self.job.rays

    def run(self, progress=None, should_cancel=None):
        """Trace on the cluster and compress (ClusterError if it cannot be reached or fails;
        BakeCancelled once ``should_cancel`` says so, checked as ranges finish)."""
        cluster = DaskCluster(self.spec, setting=self.setting)
        try:
            if should_cancel is not None and should_cancel():      # Esc while the workers started
                raise BakeCancelled("bake cancelled")
            rows, backend = cluster.trace(self.data, progress=progress, should_cancel=should_cancel)
        finally:
            cluster.close()
        self.job.run_traced(rows, backend, cluster.back_hit)

    def finish(self):
        return self.job.finish()

    def discard(self):
        self.job.discard()

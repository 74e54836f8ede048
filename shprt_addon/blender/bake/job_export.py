"""A BakeJob's tracing as a job file's arrays, and the checks that traced rows fit a .blend.

``bake --export-job`` and ``bake --cluster`` read the scene once (BakeJob with no
ray structure) and describe everything the tracing needs as a core BakeJobData;
``apply-job`` reads the .blend again and must find exactly the sample points the
job was made from before it writes a single attribute.
"""

import dataclasses

import numpy as np

from ... import __version__
from ...core.job.job_file import BakeJobData
from ...core.sampling.surface_points import point_trace_options
from ..scene.bake_inputs import BakeInputError

def job_data(job, light=None, light_source=None, bake=None):
    """BakeJobData of a prepared BakeJob (its targets and occluder_geometry).

    light : optional (bands**2, 3) light coefficients, unwindowed; light_source : str, its origin.
    bake : dict, JSON-able: how the scene was read and the rows are treated (remote_bake.SceneReading),
    so that apply-job does the same.

    The per-point geometry bake_transfer takes beyond positions and normals (spacing,
    inward, face_normals: core/sampling/surface_points.point_trace_options) goes along
    as the job's point arrays, so a worker lifts its rays exactly as the bake would.
    """
    vertices, triangles = job.occluder_geometry
    samples = [t.samples for t in job.targets]
    objects = [{"name": t.name, "domain": s.domain, "vertices": n, "elements": int(s.element_to_point.shape[0]),
                "points": int(s.positions.shape[0]), "degenerate": int(s.degenerate)}
               for t, s, n in zip(job.targets, samples, job.vertex_counts)]
    settings = {
        "transfer": dataclasses.asdict(job.settings),
        # How the workers' Embree tests triangles (raytrace/traversal.py); a job from before
        # the setting has none and was traced watertight (farm/trace_range.job_traversal).
        "traversal": job.traversal,
        "compression": dataclasses.asdict(job.compression),
        "bake": dict(bake or {}),
        "objects": objects,
        "light_source": light_source,
        "notes": list(job.notes),
        "occluder_census": job.occluders,
        "created_by": f"shprt {__version__}",
    }
    light = np.zeros((0, 3)) if light is None else np.asarray(light, dtype=np.float64).reshape(-1, 3)
    points = _concatenate([s.positions for s in samples], (0, 3))
    normals = _concatenate([s.normals for s in samples], (0, 3))
    point_arrays = _point_arrays(job.targets)
    if job.gather is not None:
        # With bounces the workers trace the gather's first pass over every point of the ray
        # scene (core/bake/bounces.py's G: the targets' points first, then the occluders'); the
        # rest of the gather runs where the rows come back (apply-job, the cluster's client).
        gather = job.gather[0]
        points, normals, point_arrays = gather.positions, gather.normals, dict(gather.geometry)
        settings["bounces"] = {"bounces": int(job.bounce_settings.bounces),
                               "tolerance": float(job.bounce_settings.tolerance),
                               "albedo": None if job.albedo_override is None else [float(a) for a in job.albedo_override],
                               "occluder_points": int(points.shape[0] - job.total_points)}
    return BakeJobData(
        occluder_vertices=vertices, occluder_triangles=triangles, points=points, normals=normals,
        element_to_point=_concatenate([s.element_to_point for s in samples], (0,)).astype(np.int64),
        light=light, settings=settings, point_arrays=point_arrays)


def _point_arrays(targets):
    """{name: (n, ...) array} of every target's point_trace_options, concatenated in target order."""
    options = [point_trace_options(t.samples) for t in targets]
    names = set(options[0]) if options else set()
    if any(set(o) != names for o in options):
        raise BakeInputError("the baked objects' sample points carry different ray-lift data; bake them "
                             "without --export-job/--cluster")
    return {name: np.concatenate([np.asarray(o[name]) for o in options]) for name in sorted(names)}


def _concatenate(arrays, empty_shape):
    return np.concatenate(arrays) if arrays else np.zeros(empty_shape)


def check_matches(job, data, blend):
    """BakeInputError naming the object unless ``job`` (a BakeJob read from ``blend``) has exactly
    the job file's objects, sample points, normals and element maps, bit for bit."""
    names = [t.name for t in job.targets]
    expected = [o["name"] for o in data.objects]
    if names != expected:
        raise BakeInputError(f"'{blend}' bakes objects {names}, the job was made for {expected}")
    # A bounce job holds the gather's point set, whose normals are the samples' made unit length.
    gather = job.gather[0] if data.bounces and job.gather is not None else None
    for target, (entry, first, stop, element_to_point) in zip(job.targets, data.object_ranges()):
        samples = target.samples
        positions, normals = ((samples.positions, samples.normals) if gather is None else
                              (gather.positions[first:stop], gather.normals[first:stop]))
        same = (samples.domain == entry["domain"]
                and np.array_equal(positions, data.points[first:stop])
                and np.array_equal(normals, data.normals[first:stop])
                and np.array_equal(samples.element_to_point, element_to_point))
        if not same:
            raise BakeInputError(f"object '{target.name}' in '{blend}' is not the one the job was made from (its "
                                 f"sample points or normals changed since the job was exported)")
    if data.bounces:
        if (gather is None or not np.array_equal(gather.positions, data.points)
                or not np.array_equal(gather.normals, data.normals)):
            raise BakeInputError(f"the occluders in '{blend}' are not the ones the bounce job was made from (their "
                                 f"sample points changed since the job was exported)")

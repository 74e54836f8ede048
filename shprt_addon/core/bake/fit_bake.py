"""One mesh's transfer by either fit: 'point' (trace at the vertices) or 'least-squares'. No bpy use.

The list of fits is defined here once (FITS) and used by the command line, the
panel and the docs.

- 'point': each traced point (core/bake/trace_points.py) gets its own transfer,
  ``rays`` rays each: today's bake.
- 'least-squares' (core/bake/least_squares_fit.py): the same total ray budget,
  points x rays, spent on the traced points and on stratified area-uniform
  samples over the triangles, ``rays / samples_per_point`` rays each; the vertex
  values are then fitted to the samples. With 256 rays and 8 samples per point, a
  mesh of P traced points traces its P points and 7 P surface samples at 32 rays.
"""

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..sampling.surface_points import (area_uniform_points, interpolated_normals, point_positions, point_trace_options,
                                      surface_trace_options, triangle_areas)
from .least_squares_fit import LeastSquaresSystem, conjugate_gradient
from .surface_error import triangle_elements
from .transfer import bake_transfer

#: The fits a bake can use, in the order the interface lists them.
FITS = ("point", "least-squares")

#: beta, the pull of each unknown towards its own traced value relative to its
#: lumped area's worth of surface samples (docs/NOTES-surface.md: how it was chosen).
DEFAULT_PULL = 0.1

#: Surface samples (including the vertex itself) per traced point: the budget split
#: (docs/NOTES-surface.md).
DEFAULT_SAMPLES_PER_POINT = 8

#: The hash stream of the fit's surface samples (three streams from here).
FIT_STREAM = 32

#: The fit's surface samples draw their ray azimuths from hash indices at and above
#: this, apart from the traced points' indices (a bake's points stay below 2^40).
FIT_SAMPLE_INDEX_BASE = 1 << 40


def check_fit(name):
    if name not in FITS:
        raise ValueError(f"fit must be one of {', '.join(FITS)}, got {name!r}")
    return name


@dataclass(frozen=True)
class FitSettings:
    """How vertex values are found. fit : one of FITS; pull : beta >= 0; samples_per_point : >= 1."""

    fit: str = "point"
    pull: float = DEFAULT_PULL
    samples_per_point: int = DEFAULT_SAMPLES_PER_POINT

    def __post_init__(self):
        check_fit(self.fit)
        if not (math.isfinite(self.pull) and self.pull >= 0):
            raise ValueError(f"least-squares pull must be finite and >= 0, got {self.pull!r}")
        if int(self.samples_per_point) != self.samples_per_point or self.samples_per_point < 1:
            raise ValueError(f"samples per point must be a whole number >= 1, got {self.samples_per_point!r}")


def least_squares_ray_plan(points, rays, samples_per_point):
    """(rays per traced point and per sample, surface samples) with at most points x rays rays in all."""
    per_sample = max(1, int(rays) // int(samples_per_point))
    samples = max(0, int(points) * int(rays) // per_sample - int(points))
    return per_sample, samples


class FitResult:
    """per_point (p, bands**2) float64 world transfer of the traced points; rays traced; report details."""

    def __init__(self, per_point, rays, details):
        self.per_point, self.rays, self.details = per_point, int(rays), details


def bake_mesh_transfer(mesh, samples, occluder, settings, fit=None, first_index=0, workers=None, progress=None,
                       should_cancel=None, trace=bake_transfer):
    """Transfer of one mesh's traced points by the chosen fit.

    mesh : world-space arrays: positions (v, 3), triangles (t, 3), triangle_corners
        (t, 3), corner_normals (c, 3) (blender/scene/bake_inputs.py's MeshArrays).
    samples : core.bake.trace_points.SamplePoints of the mesh.
    settings : core.bake.transfer.TransferSettings (rays: per traced point, the budget).
    fit : FitSettings (default 'point').
    first_index : global index of the mesh's first traced point (as bake_transfer).
    progress : optional callable(done, total) in traced points' worth of rays.
    trace : the tracer, bake_transfer's signature (the caller's, so a test can watch it).
    Returns FitResult.
    """
    fit = fit or FitSettings()
    count = samples.positions.shape[0]
    options = point_trace_options(samples)
    if fit.fit == "point" or count == 0:
        per_point = trace(samples.positions, samples.normals, occluder, settings, first_index=first_index,
                          workers=workers, progress=progress, should_cancel=should_cancel, **options)
        return FitResult(per_point, count * settings.rays, {"fit": "point"})
    per_sample, sample_count = least_squares_ray_plan(count, settings.rays, fit.samples_per_point)
    sample_settings = replace(settings, rays=per_sample)
    total = count + sample_count

    def part_progress(offset):
        if progress is None:
            return None
        return lambda done, _n: progress(round((offset + done) * count / total), count)

    traced = trace(samples.positions, samples.normals, occluder, sample_settings, first_index=first_index,
                   workers=workers, progress=part_progress(0), should_cancel=should_cancel, **options)
    areas = triangle_areas(mesh.positions, mesh.triangles)
    triangle, barycentric = area_uniform_points(mesh.positions, mesh.triangles, sample_count, settings.seed,
                                                stream=FIT_STREAM, first_index=first_index * settings.rays)
    normals, usable = interpolated_normals(mesh.corner_normals, mesh.triangle_corners, triangle, barycentric)
    triangle, barycentric, normals = triangle[usable], barycentric[usable], normals[usable]
    positions = point_positions(mesh.positions, mesh.triangles, triangle, barycentric)
    # Surface samples get the same kind of per-point geometry the traced points carry (none on a tracer
    # that takes none), so that the fit's samples and the vertices are traced alike.
    sample_options = surface_trace_options(mesh.positions, mesh.triangles, triangle, normals) if options else {}
    values = trace(positions, normals, occluder, sample_settings,
                   first_index=FIT_SAMPLE_INDEX_BASE + first_index * settings.rays, workers=workers,
                   progress=part_progress(count), should_cancel=should_cancel, **sample_options)
    solve_start = time.perf_counter()
    weights = np.full(triangle.shape[0], float(areas.sum()) / max(sample_count, 1))
    unknowns = samples.element_to_point[triangle_elements(samples.domain, mesh.triangles, mesh.triangle_corners)]
    system = LeastSquaresSystem(count, unknowns, areas, triangle, barycentric, weights, fit.pull)
    per_point, iterations = conjugate_gradient(system, system.right_hand_side(values, traced), start=traced)
    solve_seconds = time.perf_counter() - solve_start
    if not np.all(np.isfinite(per_point)):
        raise FloatingPointError("the least-squares solve produced NaN or Inf transfer values")
    return FitResult(per_point, total * per_sample,
                     {"fit": "least-squares", "fit_samples": int(triangle.shape[0]),
                      "fit_rays_per_sample": per_sample, "fit_pull": fit.pull, "fit_iterations": int(iterations),
                      "fit_solve_seconds": solve_seconds})

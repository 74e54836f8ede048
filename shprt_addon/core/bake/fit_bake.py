"""One mesh's transfer by either fit: 'point' (trace at the vertices) or 'least-squares'. No bpy use.

The list of fits is defined here once (FITS) and used by the command line, the
panel and the docs.

- 'point': each traced point (core/bake/trace_points.py) gets its own transfer,
  ``rays`` rays each: today's bake.
- 'least-squares' (core/bake/least_squares_fit.py): the point bake first, unchanged
  (each traced point its full ``rays``), then surface samples on top at
  ``rays / samples_per_point`` rays each: a pilot (core/bake/held_out_choice.py
  decides from it whether the fit pays on this mesh, and with which pull), and only
  if it pays, the rest. Where it does not pay (dense meshes) the mesh keeps its point
  values, bit for bit, at the pilot's extra cost (1 / samples_per_point of the point
  bake's rays); where it pays, (samples_per_point - 1) samples per traced point in all,
  so the bake traces up to about twice the point bake's rays. The vertices keep all
  their rays because one R-ray Fibonacci estimate is far less noisy than R / m
  samples' worth of (R / m)-ray ones (docs/NOTES-surface.md).
"""
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..sampling.surface_points import (area_uniform_points, interpolated_normals, point_positions, point_trace_options,
                                      surface_trace_options, triangle_areas)
from .held_out_choice import choose_fit
from .least_squares_fit import LeastSquaresSystem, SparsePattern, conjugate_gradient
from .surface_error import triangle_elements
from .transfer import bake_transfer

#: The fits a bake can use, in the order the interface lists them.
FITS = ("point", "least-squares")

#: The candidate pulls beta (core/bake/held_out_choice.py), strongest first, a factor of 4
#: apart: the held-out choice takes the best of these, or none. The range spans what the
#: meshes of docs/NOTES-surface.md chose, 1/64 (a 2-triangle ground under a cube's shadow)
#: to 64 (dense meshes at few rays), and one step beyond at each end.
DEFAULT_PULLS = (256.0, 64.0, 16.0, 4.0, 1.0, 0.25, 1 / 16, 1 / 64, 1 / 256)

#: Surface samples per traced point, m: (m - 1) samples per traced point on top of the
#: point bake, each at rays / m (docs/NOTES-surface.md).
DEFAULT_SAMPLES_PER_POINT = 8

#: At most this many samples per traced point (the hash index stride below).
MAX_SAMPLES_PER_POINT = 1024

#: The pilot has one surface sample per this many traced points (at least MIN_FIT_SAMPLES):
#: on a dense mesh, where the fit seldom pays, it costs 1 / (8 m) of the point bake's rays.
PILOT_POINTS_PER_SAMPLE = 8

#: At least this many surface samples per mesh, pilot and all: the held-out choice needs a few
#: hundred to tell the fits apart, and on a mesh of a few vertices they cost little.
MIN_FIT_SAMPLES = 512

#: The hash stream of the pilot's surface samples (three streams from here), and of the rest's.
FIT_STREAM = 32
FIT_REST_STREAM = FIT_STREAM + 3

#: The fit's surface samples draw their ray azimuths from hash indices at and above
#: this, apart from the traced points' indices (a bake's points stay below 2^40).
FIT_SAMPLE_INDEX_BASE = 1 << 40

#: A mesh's samples use the hash indices from FIT_SAMPLE_INDEX_BASE + FIT_INDEX_STRIDE x
#: (its first traced point's global index): at least as many as any mesh's samples
#: (max(MIN_FIT_SAMPLES, (m - 1) P) <= stride x P), so meshes never share an index.
FIT_INDEX_STRIDE = 1 << 12


def check_fit(name):
    if name not in FITS:
        raise ValueError(f"fit must be one of {', '.join(FITS)}, got {name!r}")
    return name


@dataclass(frozen=True)
class FitSettings:
    """How vertex values are found.

    fit : one of FITS; pulls : candidate betas > 0, strongest first (core/bake/held_out_choice.py);
    samples_per_point : m, 1 <= m <= MAX_SAMPLES_PER_POINT; held_out : choose by held-out
    samples (False: always fit with pulls[0], for measurement only).
    """

    fit: str = "point"
    pulls: tuple = DEFAULT_PULLS
    samples_per_point: int = DEFAULT_SAMPLES_PER_POINT
    held_out: bool = True
    rest_min_gain: float = 0.0

    def __post_init__(self):
        check_fit(self.fit)
        pulls = tuple(self.pulls)
        if not pulls or not all(isinstance(p, (int, float)) and math.isfinite(p) and p > 0 for p in pulls):
            raise ValueError(f"least-squares pulls must be finite and > 0, got {self.pulls!r}")
        object.__setattr__(self, "pulls", tuple(float(p) for p in pulls))
        m = self.samples_per_point
        if int(m) != m or not 1 <= m <= MAX_SAMPLES_PER_POINT:
            raise ValueError(f"samples per point must be a whole number from 1 to {MAX_SAMPLES_PER_POINT}, got {m!r}")


def least_squares_sample_plan(points, rays, samples_per_point):
    """(rays per surface sample, pilot samples, all samples) for P traced points at R rays.

    All: (m - 1) P samples, at least MIN_FIT_SAMPLES (none when m = 1); the pilot: P /
    PILOT_POINTS_PER_SAMPLE of them, at least MIN_FIT_SAMPLES, at most all. Each at max(1, R // m) rays.
    """
    m = int(samples_per_point)
    per_sample = max(1, int(rays) // m)
    total = max((m - 1) * int(points), MIN_FIT_SAMPLES) if m > 1 and points > 0 else 0
    pilot = min(total, max(-(-int(points) // PILOT_POINTS_PER_SAMPLE), MIN_FIT_SAMPLES))
    return per_sample, pilot, total


class FitResult:
    """per_point (p, bands**2) float64 world transfer of the traced points; rays traced; report details."""

    def __init__(self, per_point, rays, details):
        self.per_point, self.rays, self.details = per_point, int(rays), details


class _SolveClock:
    """Wall and CPU seconds of the fit's work besides tracing (the held-out choice and the final solve)."""

    def __init__(self):
        self.wall = self.cpu = 0.0
        self.resume()

    def resume(self):
        self._wall, self._cpu = time.perf_counter(), time.process_time()

    def pause(self):
        self.wall += time.perf_counter() - self._wall
        self.cpu += time.process_time() - self._cpu

    def stop(self):
        self.pause()
        return {"fit_solve_seconds": self.wall, "fit_solve_cpu_seconds": self.cpu}


def _surface_samples(mesh, count, seed, stream, first_index, with_options):
    """(triangle (n,), barycentric (n, 3), positions (n, 3), normals (n, 3), trace options) of count samples;
    samples whose blended normal vanishes are dropped (n <= count)."""
    triangle, barycentric = area_uniform_points(mesh.positions, mesh.triangles, count, seed, stream=stream,
                                                first_index=first_index)
    normals, usable = interpolated_normals(mesh.corner_normals, mesh.triangle_corners, triangle, barycentric)
    triangle, barycentric, normals = triangle[usable], barycentric[usable], normals[usable]
    positions = point_positions(mesh.positions, mesh.triangles, triangle, barycentric)
    # Surface samples get the same kind of per-point geometry the traced points carry (none on a tracer
    # that takes none), so that the fit's samples and the vertices are traced alike.
    options = surface_trace_options(mesh.positions, mesh.triangles, triangle, normals) if with_options else {}
    return triangle, barycentric, positions, normals, options


def bake_mesh_transfer(mesh, samples, occluder, settings, fit=None, first_index=0, workers=None, progress=None,
                       should_cancel=None, trace=bake_transfer):
    """Transfer of one mesh's traced points by the chosen fit.

    mesh : world-space arrays: positions (v, 3), triangles (t, 3), triangle_corners
        (t, 3), corner_normals (c, 3) (blender/scene/bake_inputs.py's MeshArrays).
    samples : core.bake.trace_points.SamplePoints of the mesh.
    settings : core.bake.transfer.TransferSettings (rays: per traced point).
    fit : FitSettings (default 'point').
    first_index : global index of the mesh's first traced point (as bake_transfer).
    progress : optional callable(done, total) in traced points' worth of rays.
    trace : the tracer, bake_transfer's signature (the caller's, so a test can watch it).
    Returns FitResult.
    """
    fit = fit or FitSettings()
    count = samples.positions.shape[0]
    options = point_trace_options(samples)
    areas = triangle_areas(mesh.positions, mesh.triangles) if count else np.zeros(0)
    per_sample, pilot_count, sample_count = least_squares_sample_plan(count, settings.rays, fit.samples_per_point)
    if fit.fit == "least-squares" and not float(areas.sum()) > 0:
        sample_count = 0                                           # no surface to sample: the point bake
    fitting = fit.fit == "least-squares" and sample_count > 0
    # Progress in traced points' worth of rays: the point bake, then the pilot, then the rest.
    budget = count * settings.rays + (sample_count * per_sample if fitting else 0)

    def part_progress(offset, rays_each):
        if progress is None:
            return None
        return lambda done, _n: progress(round((offset + done * rays_each) * count / max(budget, 1)), count)

    traced = trace(samples.positions, samples.normals, occluder, settings, first_index=first_index,
                   workers=workers, progress=part_progress(0, settings.rays), should_cancel=should_cancel, **options)
    if not fitting:
        return FitResult(traced, count * settings.rays, {"fit": fit.fit if count else "point"} if fit.fit == "point"
                         else {"fit": "least-squares", "fit_choice": "point", "fit_samples": 0})
    sample_settings = replace(settings, rays=per_sample)
    index = first_index * FIT_INDEX_STRIDE
    pilot = _surface_samples(mesh, pilot_count, settings.seed, FIT_STREAM, index, bool(options))
    pilot_values = trace(pilot[2], pilot[3], occluder, sample_settings, first_index=FIT_SAMPLE_INDEX_BASE + index,
                         workers=workers, progress=part_progress(count * settings.rays, per_sample),
                         should_cancel=should_cancel, **pilot[4])
    rays = count * settings.rays + pilot[0].shape[0] * per_sample          # what was traced
    clock = _SolveClock()
    unknowns = samples.element_to_point[triangle_elements(samples.domain, mesh.triangles, mesh.triangle_corners)]
    pattern = SparsePattern(count, unknowns)
    if fit.held_out:
        choice = choose_fit(pattern, areas, unknowns, pilot[0], pilot[1], pilot_values, traced, fit.pulls)
        pull, held_out, gain = choice.pull, choice.figures(), choice.gain
    else:
        pull, held_out, gain = fit.pulls[0], None, 1.0
    details = {"fit": "least-squares", "fit_rays_per_sample": per_sample, "fit_held_out": held_out}
    if pull is None:
        details.update(fit_choice="point", fit_samples=int(pilot[0].shape[0]), fit_pull=None, fit_iterations=0,
                       **clock.stop())
        return FitResult(traced, rays, details)
    clock.pause()
    # The rest costs (m - 1 - P / pilot) / m of the point bake's rays: only for a clear gain (REST_MIN_GAIN);
    # a smaller one is taken from the pilot alone, which is already traced.
    rest_count = sample_count - pilot_count if gain >= fit.rest_min_gain else 0
    rest = _surface_samples(mesh, rest_count, settings.seed, FIT_REST_STREAM, index + pilot_count, bool(options))
    rest_values = trace(rest[2], rest[3], occluder, sample_settings,
                        first_index=FIT_SAMPLE_INDEX_BASE + index + pilot_count, workers=workers,
                        progress=part_progress(rays, per_sample), should_cancel=should_cancel, **rest[4])
    rays += rest[0].shape[0] * per_sample
    clock.resume()
    triangle = np.concatenate([pilot[0], rest[0]])
    barycentric = np.concatenate([pilot[1], rest[1]])
    values = np.concatenate([pilot_values, rest_values])
    # Both sets are stratified area-uniform, so together they are area-uniform at sample_count per total area.
    weights = np.full(triangle.shape[0], float(areas.sum()) / (pilot_count + rest_count))
    system = LeastSquaresSystem(count, unknowns, areas, triangle, barycentric, weights, pull, pattern=pattern)
    per_point, iterations = conjugate_gradient(system, system.right_hand_side(values, traced), start=traced)
    if not np.all(np.isfinite(per_point)):
        raise FloatingPointError("the least-squares solve produced NaN or Inf transfer values")
    details.update(fit_choice="least-squares", fit_samples=int(triangle.shape[0]), fit_pull=pull,
                   fit_iterations=int(iterations), **clock.stop())
    return FitResult(per_point, rays, details)

"""One mesh's transfer by either fit: 'point' (trace at the vertices) or 'least-squares'. No bpy use.

The list of fits is defined here once (FITS) and used by the command line, the
panel and the docs.

- 'point': each traced point (core/bake/trace_points.py) gets its own transfer,
  ``rays`` rays each: today's bake.
- 'least-squares' (core/bake/least_squares_fit.py): the point bake first, unchanged
  (each traced point its full ``rays``), then surface samples on top, ``rays /
  ray_divisor`` rays each, in up to two stages:

  1. the first samples, one per ``points_per_sample`` traced points (at least
     MIN_FIT_SAMPLES): core/bake/held_out_choice.py decides from them whether the fit
     pays on this mesh, and with which pull. Where it does not (most dense meshes) the
     mesh keeps its point values, bit for bit, at 1/64 more rays (the defaults 8 and 8);
  2. where the best fit's held-out score beats the point values' by at least
     ``more_min_gain`` (significant or not yet), more samples, up to ``samples_per_point - 1``
     per traced point in all, the choice made again on all of them, and the fit solved on
     all of them (or the point values kept, if the gain is not significant there either).
     The bake then traces up to about twice the point bake's rays.

  The vertices keep all their rays because one R-ray Fibonacci estimate is far less
  noisy than the same rays spread over R / 8-ray samples: a fit that takes rays from
  the vertices loses on dense meshes (docs/NOTES-surface.md).
"""

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..sampling.surface_points import (area_uniform_points, interpolated_normals, point_positions, point_trace_options,
                                      surface_trace_options, triangle_areas)
from .held_out_choice import choose_fit
from .least_squares_fit import SampledProblem
from .surface_error import triangle_elements
from .transfer import bake_transfer

#: The fits a bake can use, in the order the interface lists them.
FITS = ("point", "least-squares")

#: The candidate pulls beta (core/bake/held_out_choice.py), strongest first, a factor of 4
#: apart: the held-out choice takes the best of these, or none. The range spans what the
#: meshes of docs/NOTES-surface.md chose, 1/256 (a 2-triangle ground under a cube's shadow,
#: the lowest tried) to 64 (the bunny at 64 rays), and a step beyond at the strong end.
DEFAULT_PULLS = (256.0, 64.0, 16.0, 4.0, 1.0, 0.25, 1 / 16, 1 / 64, 1 / 256)

#: The surface samples get rays / RAY_DIVISOR rays each (at least 1): many cheap samples spread
#: over the triangles see more of a shadow between the vertices than a few exact ones.
DEFAULT_RAY_DIVISOR = 8

#: One surface sample per this many traced points: on a dense mesh, where the fit seldom pays,
#: the samples then cost 1 / (8 x 8) of the point bake's rays.
DEFAULT_POINTS_PER_SAMPLE = 8

#: At least this many surface samples per mesh: the held-out choice needs a few hundred to tell
#: the fits apart (its standard error), and on a mesh of a few vertices they cost little.
MIN_FIT_SAMPLES = 512

#: Stage 2: up to (this - 1) surface samples per traced point in all, when the first stage's held-out
#: score gains at least DEFAULT_MORE_MIN_GAIN. The held-out score includes the samples' own noise
#: (at rays / 8, most of it), so a gain of 1 % in the score is a much larger one in the surface error
#: (docs/NOTES-surface.md: a 483-triangle Suzanne's stage-1 gains of 1-5 % went to 11-14 % lower
#: surface errors after stage 2); the dense meshes' gains of 0.0-0.5 % stay at stage 1.
DEFAULT_SAMPLES_PER_POINT = 8
DEFAULT_MORE_MIN_GAIN = 0.01

#: Stage 2 re-chooses on one fold from this many samples on (half the solves: what a 1M-triangle mesh's
#: stage 2 costs), on two below: one fold's standard error is about twice two folds', and a 483-triangle
#: Suzanne's 1834 samples at 256 rays showed a 15 % gain at 2.9 standard errors with one fold (kept the
#: traced values) and at 7.3 with two (docs/NOTES-surface.md).
ONE_FOLD_MIN_SAMPLES = 1 << 16

#: At most this many surface samples per traced point (points_per_sample >= 1 / this, samples_per_point
#: <= this + 1).
MAX_SAMPLES_PER_POINT = 64

#: The hash streams of the fit's first and second stage's surface samples (three streams from each).
FIT_STREAM = 32
FIT_MORE_STREAM = FIT_STREAM + 3

#: The fit's surface samples draw their ray azimuths from hash indices at and above
#: this, apart from the traced points' indices (a bake's points stay below 2^40).
FIT_SAMPLE_INDEX_BASE = 1 << 40

#: A mesh's samples use the hash indices from FIT_SAMPLE_INDEX_BASE + FIT_INDEX_STRIDE x
#: (its first traced point's global index): at least as many as any mesh's samples
#: (max(MIN_FIT_SAMPLES, MAX_SAMPLES_PER_POINT x P) <= stride x P), so meshes never share an index.
FIT_INDEX_STRIDE = 1 << 12


def check_fit(name):
    if name not in FITS:
        raise ValueError(f"fit must be one of {', '.join(FITS)}, got {name!r}")
    return name


@dataclass(frozen=True)
class FitSettings:
    """How vertex values are found.

    fit : one of FITS; pulls : candidate betas > 0, strongest first (core/bake/held_out_choice.py);
    held_out : choose by held-out samples (False: always fit with pulls[0], for measurement only);
    ray_divisor : >= 1, the samples' rays are rays // ray_divisor (at least 1);
    points_per_sample : one first-stage sample per this many traced points (at least MIN_FIT_SAMPLES);
    samples_per_point, more_min_gain : the second stage (module docstring): up to samples_per_point - 1
    samples per traced point in all, when the first stage's held-out gain is at least more_min_gain
    (1 or more: never).
    """

    fit: str = "point"
    pulls: tuple = DEFAULT_PULLS
    held_out: bool = True
    ray_divisor: int = DEFAULT_RAY_DIVISOR
    points_per_sample: float = DEFAULT_POINTS_PER_SAMPLE
    samples_per_point: int = DEFAULT_SAMPLES_PER_POINT
    more_min_gain: float = DEFAULT_MORE_MIN_GAIN

    def __post_init__(self):
        check_fit(self.fit)
        pulls = tuple(self.pulls)
        if not pulls or not all(isinstance(p, (int, float)) and math.isfinite(p) and p > 0 for p in pulls):
            raise ValueError(f"least-squares pulls must be finite and > 0, got {self.pulls!r}")
        object.__setattr__(self, "pulls", tuple(float(p) for p in pulls))
        if int(self.ray_divisor) != self.ray_divisor or self.ray_divisor < 1:
            raise ValueError(f"the samples' ray divisor must be a whole number >= 1, got {self.ray_divisor!r}")
        p = self.points_per_sample
        if not (isinstance(p, (int, float)) and math.isfinite(p) and p >= 1 / MAX_SAMPLES_PER_POINT):
            raise ValueError(f"points per sample must be at least 1/{MAX_SAMPLES_PER_POINT}, got {p!r}")
        m = self.samples_per_point
        if int(m) != m or not 1 <= m <= MAX_SAMPLES_PER_POINT + 1:
            raise ValueError(f"samples per point must be a whole number from 1 to {MAX_SAMPLES_PER_POINT + 1}, "
                             f"got {m!r}")
        if not (isinstance(self.more_min_gain, (int, float)) and math.isfinite(self.more_min_gain)):
            raise ValueError(f"the second stage's minimum gain must be a finite number, got {self.more_min_gain!r}")


def least_squares_sample_plan(points, rays, fit):
    """(rays per surface sample, first-stage samples, samples of both stages) for P traced points at R rays
    with FitSettings fit: max(MIN_FIT_SAMPLES, ceil(P / points_per_sample)) first, at least that many and
    (samples_per_point - 1) P in all (none without points), each at max(1, R // ray_divisor) rays."""
    per_sample = max(1, int(rays) // int(fit.ray_divisor))
    if points <= 0:
        return per_sample, 0, 0
    first = max(MIN_FIT_SAMPLES, math.ceil(int(points) / fit.points_per_sample))
    return per_sample, first, max(first, (int(fit.samples_per_point) - 1) * int(points))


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
                       should_cancel=None, trace=bake_transfer, traced_values=None):
    """Transfer of one mesh's traced points by the chosen fit.

    mesh : world-space arrays: positions (v, 3), triangles (t, 3), triangle_corners
        (t, 3), corner_normals (c, 3) (blender/scene/bake_inputs.py's MeshArrays).
    samples : core.bake.trace_points.SamplePoints of the mesh.
    settings : core.bake.transfer.TransferSettings (rays: per traced point).
    fit : FitSettings (default 'point').
    first_index : global index of the mesh's first traced point (as bake_transfer).
    progress : optional callable(done, total) in traced points' worth of rays.
    trace : the tracer, bake_transfer's signature (the caller's, so a test can watch it).
    traced_values : optional (p, bands**2), the point bake of these points already traced (a bounce
        gather's direct part is, bit for bit): not traced again, and not counted in the result's rays.
    Returns FitResult.
    """
    fit = fit or FitSettings()
    count = samples.positions.shape[0]
    options = point_trace_options(samples)
    # Areas only where a fit uses them: the point bake of a big mesh need not measure them again.
    areas = triangle_areas(mesh.positions, mesh.triangles) if count and fit.fit == "least-squares" \
        else np.zeros(0)
    per_sample, sample_count, most = least_squares_sample_plan(count, settings.rays, fit)
    if fit.fit == "least-squares" and not float(areas.sum()) > 0:
        sample_count = 0                                           # no surface to sample: the point bake
    fitting = fit.fit == "least-squares" and sample_count > 0
    # Progress in traced points' worth of rays: the point bake, then the surface samples.
    budget = count * settings.rays + (sample_count * per_sample if fitting else 0)

    def part_progress(offset, rays_each):
        if progress is None:
            return None
        return lambda done, _n: progress(min(count, round((offset + done * rays_each) * count / max(budget, 1))),
                                         count)

    if traced_values is None:
        traced = trace(samples.positions, samples.normals, occluder, settings, first_index=first_index,
                       workers=workers, progress=part_progress(0, settings.rays), should_cancel=should_cancel,
                       **options)
        point_rays = count * settings.rays
    else:
        traced, point_rays = np.asarray(traced_values, dtype=np.float64), 0
    if not fitting:
        return FitResult(traced, point_rays, {"fit": fit.fit if count else "point"} if fit.fit == "point"
                         else {"fit": "least-squares", "fit_choice": "point", "fit_samples": 0})
    index = first_index * FIT_INDEX_STRIDE
    sample_settings = replace(settings, rays=per_sample)

    def traced_samples(number, stream, offset, done):
        """(triangle (n,), barycentric (n, 3), values (n, k)) of ``number`` samples, hash indices from offset."""
        triangle, barycentric, positions, normals, sample_options = _surface_samples(
            mesh, number, settings.seed, stream, index + offset, bool(options))
        values = trace(positions, normals, occluder, sample_settings,
                       first_index=FIT_SAMPLE_INDEX_BASE + index + offset, workers=workers,
                       progress=part_progress(done, per_sample), should_cancel=should_cancel, **sample_options)
        return triangle, barycentric, values

    triangle, barycentric, values = traced_samples(sample_count, FIT_STREAM, 0, count * settings.rays)
    rays = point_rays + triangle.shape[0] * per_sample                     # what was traced
    clock = _SolveClock()
    unknowns = samples.element_to_point[triangle_elements(samples.domain, mesh.triangles, mesh.triangle_corners)]
    problem = SampledProblem(count, unknowns, areas, triangle)
    choice = choose_fit(problem, areas, unknowns, triangle, barycentric, values, traced, fit.pulls) \
        if fit.held_out else None
    # Stage 2 on a gain of 1 % or more, significant or not yet: a mid-size mesh's 512 first samples often cannot
    # show a real gain beyond HELD_OUT_MARGIN (Suzanne-483: 1.3-1.7 standard errors), its 7 P samples can.
    if choice is not None and choice.gain >= fit.more_min_gain and most > sample_count:
        clock.pause()                                              # stage 2: more samples, chosen again
        budget += (most - sample_count) * per_sample
        more = traced_samples(most - sample_count, FIT_MORE_STREAM, sample_count, rays)
        rays += more[0].shape[0] * per_sample
        clock.resume()
        triangle, barycentric = np.concatenate([triangle, more[0]]), np.concatenate([barycentric, more[1]])
        values = np.concatenate([values, more[2]])
        sample_count = most
        problem = SampledProblem(count, unknowns, areas, triangle)
        # With more samples the data term is more reliable, so the best pull is no stronger than stage 1's:
        # the walk starts there (2-3 candidates instead of the whole list); and a large set scores well with
        # one fold (the even samples held out), at half the solves.
        weaker = tuple(pull for pull in fit.pulls if pull <= choice.best) or (choice.best,)
        folds = 1 if triangle.shape[0] >= ONE_FOLD_MIN_SAMPLES else 2
        choice = choose_fit(problem, areas, unknowns, triangle, barycentric, values, traced, weaker, folds=folds)
    pull = choice.pull if choice is not None else fit.pulls[0]
    details = {"fit": "least-squares", "fit_samples": int(triangle.shape[0]), "fit_rays_per_sample": per_sample,
               "fit_held_out": choice.figures() if choice is not None else None, "fit_pull": pull}
    if pull is None:
        details.update(fit_choice="point", fit_iterations=0, **clock.stop())
        return FitResult(traced, rays, details)
    # Both stages' samples are stratified area-uniform, so together each stands for the same share of the area.
    weights = np.full(triangle.shape[0], float(areas.sum()) / sample_count)
    per_point, iterations = problem.solve(problem.system(triangle, barycentric, weights, pull), values, traced)
    if not np.all(np.isfinite(per_point)):
        raise FloatingPointError("the least-squares solve produced NaN or Inf transfer values")
    details.update(fit_choice="least-squares", fit_iterations=int(iterations), **clock.stop())
    return FitResult(per_point, rays, details)

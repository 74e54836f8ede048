"""The surface error: what a user sees between the vertices, not only at them. No bpy use.

A renderer shows a vertex bake through barycentric interpolation over each
triangle. The surface error compares that interpolated transfer with a reference
transfer traced at random points on the surface:

- points: ``count`` stratified area-uniform points on the mesh's triangles
  (core/sampling/surface_points.py), each with the interpolated shading normal
  (the corner normals blended, as a renderer blends them); points whose blended
  normal vanishes are skipped;
- interpolated: the stored per-element transfer (vertices for the POINT domain,
  corners for CORNER, as core/bake/trace_points.py maps them; decoded codes when
  the bake is quantized) blended with the point's barycentrics;
- reference: bake_transfer at the points with ``reference_rays`` rays each (the
  Fibonacci sampler, a seed of its own);
- figures: ``ao_rms``, the RMS over the points of AO(interpolated) - AO(reference)
  with AO = T_0 / (pi Y00) (1 for an open point); and, under a light L (k, 3),
  ``irradiance_rms_percent``, the RMS of the luminance of E = T L (interpolated
  minus reference) as a percentage of the mean reference luminance (the scale
  --target-error uses).

The reference's own noise enters both figures: at 4096 Fibonacci rays it is
well below 0.005 AO (docs/NOTES-surface.md).
"""

import math

import numpy as np

from ..colour import luminance
from ..sampling.surface_points import (area_uniform_points, interpolate_on_triangles, interpolated_normals,
                                      point_positions, point_trace_options, surface_trace_options)
from .transfer import AO_NORMALISER, TransferSettings, bake_transfer

#: Reference rays per surface point by default: the reference must be far less
#: noisy than the bakes it judges (256 rays and up); Fibonacci at 4096 rays is.
DEFAULT_REFERENCE_RAYS = 4096

#: The hash stream of the surface-error points (three streams from here), apart
#: from every other use of the bake's seed.
SURFACE_ERROR_STREAM = 16

#: The reference's seed is the bake's plus this, so the reference's ray azimuths
#: are not the bake's own.
REFERENCE_SEED_OFFSET = 0x5EED


def triangle_elements(domain, triangles, triangle_corners):
    """(t, 3) int64 elements of each triangle's corners: vertices (POINT) or corners (CORNER)."""
    if domain == 'POINT':
        return np.asarray(triangles, dtype=np.int64)
    if domain == 'CORNER':
        return np.asarray(triangle_corners, dtype=np.int64)
    raise ValueError(f"domain must be 'POINT' or 'CORNER', got {domain!r}")


def surface_error_figures(interpolated, reference, light=None):
    """Surface error figures of transfer at the same points.

    interpolated, reference : (n, k) float, transfer at n points.
    light : optional (k', 3) with k' >= k, RGB light coefficients.
    Returns {"points": n, "ao_rms": float, "irradiance_rms_percent": float or None}
    (None without a light or when the mean reference luminance is not positive).
    """
    t = np.asarray(interpolated, dtype=np.float64)
    r = np.asarray(reference, dtype=np.float64)
    ao_error = (t[:, 0] - r[:, 0]) / AO_NORMALISER
    figures = {"points": int(t.shape[0]), "ao_rms": float(np.sqrt(np.mean(ao_error ** 2))) if t.size else 0.0,
               "irradiance_rms_percent": None}
    if light is not None and t.shape[0]:
        weights = luminance(np.asarray(light, dtype=np.float64)[:t.shape[1]])      # (k,)
        e_ref = r @ weights
        mean = float(np.mean(e_ref))
        if mean > 0 and math.isfinite(mean):
            rms = float(np.sqrt(np.mean((t @ weights - e_ref) ** 2)))
            figures["irradiance_rms_percent"] = 100.0 * rms / mean
    return figures


class SurfacePoints:
    """Random points on one mesh and its reference transfer there.

    triangle (n,) int64, barycentric (n, 3), positions (n, 3), normals (n, 3) unit;
    reference (n, bands**2) float64 once traced.
    """

    def __init__(self, mesh, count, seed):
        self.mesh = mesh
        triangle, barycentric = area_uniform_points(mesh.positions, mesh.triangles, count, seed,
                                                    stream=SURFACE_ERROR_STREAM)
        normals, usable = interpolated_normals(mesh.corner_normals, mesh.triangle_corners, triangle, barycentric)
        self.triangle, self.barycentric, self.normals = triangle[usable], barycentric[usable], normals[usable]
        self.positions = point_positions(mesh.positions, mesh.triangles, self.triangle, self.barycentric)
        self.reference = None

    def trace_reference(self, occluder, bands, rays, seed, workers=None, should_cancel=None, local_geometry=False):
        """(n, bands**2) the reference transfer; local_geometry: give the tracer each point's own
        triangle (surface_trace_options), as the bake's traced points carry theirs."""
        settings = TransferSettings(bands=bands, rays=rays, sampler="fibonacci",
                                    seed=(int(seed) + REFERENCE_SEED_OFFSET) % 2 ** 63)
        options = (surface_trace_options(self.mesh.positions, self.mesh.triangles, self.triangle, self.normals)
                   if local_geometry else {})
        self.reference = bake_transfer(self.positions, self.normals, occluder, settings, workers=workers,
                                       should_cancel=should_cancel, **options)
        return self.reference

    def interpolate(self, per_element, domain, mesh):
        """(n, k) the stored transfer (e, k) of ``domain`` blended at the points."""
        elements = triangle_elements(domain, mesh.triangles, mesh.triangle_corners)
        return interpolate_on_triangles(per_element, elements, self.triangle, self.barycentric)


def measure_surface_error(mesh, domain, per_element, occluder, bands, seed, count,
                          reference_rays=DEFAULT_REFERENCE_RAYS, light=None, workers=None, should_cancel=None,
                          local_geometry=False):
    """The surface error of one mesh's stored transfer.

    mesh : world-space arrays with positions (v, 3), triangles (t, 3) vertex indices,
        triangle_corners (t, 3) corner indices, corner_normals (c, 3)
        (blender/scene/bake_inputs.py's MeshArrays).
    domain : 'POINT' or 'CORNER'; per_element : (v or c, bands**2) the transfer as stored.
    occluder : the bake's occlusion back end; count : surface points; light : optional (k', 3).
    local_geometry : trace the reference with each point's own triangle as its face (when the
        bake's traced points carry such geometry: core/sampling/surface_points.py).
    Returns the report entry {"points", "reference_rays", "ao_rms", "irradiance_rms_percent"}.
    """
    points = SurfacePoints(mesh, count, seed)
    reference = points.trace_reference(occluder, bands, reference_rays, seed, workers, should_cancel, local_geometry)
    figures = surface_error_figures(points.interpolate(per_element, domain, mesh), reference, light)
    return {"points": figures["points"], "reference_rays": int(reference_rays), "ao_rms": figures["ao_rms"],
            "irradiance_rms_percent": figures["irradiance_rms_percent"]}


class SurfaceErrorSettings:
    """Whether and how a bake measures each object's surface error (``bake --surface-error N``).

    points : surface points per object (>= 1); reference_rays : rays per point (1 .. MAX_RAYS).
    """

    def __init__(self, points, reference_rays=DEFAULT_REFERENCE_RAYS):
        if isinstance(points, bool) or int(points) != points or points < 1:
            raise ValueError(f"surface-error points must be a whole number of at least 1, got {points!r}")
        TransferSettings(rays=reference_rays)          # the same range check as a bake's rays
        self.points, self.reference_rays = int(points), int(reference_rays)

    def measure(self, mesh, samples, per_element, occluder, settings, light=None, workers=None,
                should_cancel=None):
        """measure_surface_error for a bake with TransferSettings ``settings`` of SamplePoints ``samples``."""
        return measure_surface_error(mesh, samples.domain, per_element, occluder, settings.bands, settings.seed,
                                     self.points, self.reference_rays, light, workers, should_cancel,
                                     local_geometry=bool(point_trace_options(samples)))

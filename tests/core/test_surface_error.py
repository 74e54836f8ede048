"""The surface error (core/bake/surface_error.py): area-uniform points, interpolation per domain, known answers."""

import math

import numpy as np
import pytest

from shprt_addon.core.bake.surface_error import (SurfaceErrorSettings, measure_surface_error,
                                                 surface_error_figures)
from shprt_addon.core.bake.transfer import AO_NORMALISER, TransferSettings, bake_transfer
from shprt_addon.core.sampling.surface_points import area_uniform_points, triangle_areas
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene

#: Points of the statistical known answers: the RMS of a blend of uniform barycentrics
#: is known in expectation; at 20000 stratified points its relative spread is < 1 %.
POINTS = 20000
STATISTICAL_RTOL = 0.03
#: float64 rounding through the bake's fixed-point sums and rotation fit.
ROUNDING = 1e-9


class Mesh:
    """The arrays measure_surface_error reads (MeshArrays' names), one corner per triangle corner."""

    def __init__(self, positions, triangles, corner_normals=None):
        self.positions = np.asarray(positions, float)
        self.triangles = np.asarray(triangles, np.int64)
        self.triangle_corners = np.arange(self.triangles.size).reshape(-1, 3)
        self.corner_vertices = self.triangles.ravel()
        self.corner_normals = (np.tile([0.0, 0.0, 1.0], (self.triangles.size, 1)) if corner_normals is None
                               else np.asarray(corner_normals, float))


def square(half=1.0):
    """Two triangles of equal area making the square [-half, half]^2 at z = 0, facing +Z."""
    v = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], float)
    return Mesh(v, [[0, 1, 2], [0, 2, 3]])


def open_transfer(count, bands=3):
    """The exact transfer of an open upward point, repeated: the plane's own vertex bake."""
    mesh = square()
    occluder = EmbreeOccluder(TriangleScene(mesh.positions, mesh.triangles))
    return bake_transfer(np.zeros((count, 3)), np.tile([0, 0, 1.0], (count, 1)), occluder,
                         TransferSettings(bands=bands, rays=16)), occluder


def test_points_are_area_uniform_and_stratified_and_skip_zero_area():
    """Each triangle gets floor or ceil of count x its share of the area; a zero-area one gets none."""
    v = np.array([[0, 0, 0], [3, 0, 0], [0, 1, 0], [1, 1, 0], [2, 2, 0]], float)
    t = np.array([[0, 1, 2], [1, 3, 2], [0, 0, 1], [2, 3, 4]])          # areas 1.5, 1, 0, 0.5
    count = 1000
    tri, bary = area_uniform_points(v, t, count, seed=3)
    share = triangle_areas(v, t) / triangle_areas(v, t).sum()
    got = np.bincount(tri, minlength=4)
    assert np.all(np.abs(got - count * share) <= 1) and got[2] == 0
    assert np.all(bary >= 0) and np.allclose(bary.sum(axis=1), 1)
    again = area_uniform_points(v, t, count, seed=3)
    assert np.array_equal(again[0], tri) and np.array_equal(again[1], bary)
    assert not np.array_equal(area_uniform_points(v, t, count, seed=4)[1], bary)


def test_points_inside_one_triangle_are_uniform():
    """Uniform barycentrics are Dirichlet(1, 1, 1): E[b_i] = 1/3, E[b_i^2] = 1/6."""
    tri, bary = area_uniform_points(np.eye(3), [[0, 1, 2]], POINTS, seed=0)
    np.testing.assert_allclose(bary.mean(axis=0), 1 / 3, rtol=STATISTICAL_RTOL)
    np.testing.assert_allclose((bary ** 2).mean(axis=0), 1 / 6, rtol=STATISTICAL_RTOL)


def test_exact_vertex_values_on_an_open_plane_have_no_surface_error():
    transfer, occluder = open_transfer(4)
    mesh = square()
    figures = measure_surface_error(mesh, 'POINT', transfer, occluder, bands=3, seed=0, count=200,
                                    reference_rays=64, light=np.eye(9, 3))
    assert figures["points"] == 200 and figures["reference_rays"] == 64
    assert figures["ao_rms"] < ROUNDING and figures["irradiance_rms_percent"] < 100 * ROUNDING


def test_one_wrong_vertex_gives_its_known_blend_error():
    """Vertex 1 of the square (only on triangle 0, half the area) off by d in AO: the interpolated error
    is d b_1 on triangle 0, so the mean square is (1/2) d^2 E[b^2] = d^2 / 12. Under a light of L_00 only,
    the irradiance error is the same share of the (open, AO 1) mean."""
    transfer, occluder = open_transfer(4)
    d = 0.2
    transfer[1, 0] += d * AO_NORMALISER
    light = np.zeros((9, 3))
    light[0] = 1.0
    figures = measure_surface_error(square(), 'POINT', transfer, occluder, bands=3, seed=1, count=POINTS,
                                    reference_rays=16, light=light)
    assert figures["ao_rms"] == pytest.approx(d / math.sqrt(12), rel=STATISTICAL_RTOL)
    assert figures["irradiance_rms_percent"] == pytest.approx(100 * d / math.sqrt(12), rel=STATISTICAL_RTOL)


def test_corner_domain_blends_each_triangles_own_corners():
    """CORNER values: triangle 0's three corners off by d, triangle 1's exact (the same vertices). A POINT
    reading would blend the shared vertices' values; per corner the error is d on half the area: d / sqrt 2."""
    transfer, occluder = open_transfer(6)
    d = 0.1
    transfer[:3, 0] += d * AO_NORMALISER
    figures = measure_surface_error(square(), 'CORNER', transfer, occluder, bands=3, seed=2, count=POINTS,
                                    reference_rays=16)
    assert figures["ao_rms"] == pytest.approx(d / math.sqrt(2), rel=STATISTICAL_RTOL)
    assert figures["irradiance_rms_percent"] is None                     # no light


def test_surface_error_sees_the_shadow_between_vertices():
    """A coarse plane whose four vertices lie outside a small roof's shadow reads AO 1 everywhere
    interpolated, but the surface under the roof is darker: the surface error must be well above 0."""
    plane = square(2.0)
    roof = np.array([[-0.3, -0.3, 0.2], [0.3, -0.3, 0.2], [0.3, 0.3, 0.2], [-0.3, 0.3, 0.2]])
    v = np.vstack([plane.positions, roof])
    t = np.vstack([plane.triangles, [[4, 5, 6], [4, 6, 7]]])
    occluder = EmbreeOccluder(TriangleScene(v, t))
    settings = TransferSettings(bands=3, rays=256)
    vertex = bake_transfer(plane.positions, np.tile([0, 0, 1.0], (4, 1)), occluder, settings)
    assert np.allclose(vertex[:, 0] / AO_NORMALISER, 1, atol=0.05)
    figures = measure_surface_error(plane, 'POINT', vertex, occluder, bands=3, seed=0, count=2000,
                                    reference_rays=256)
    assert figures["ao_rms"] > 0.05


def test_figures_of_identical_transfer_are_zero_and_bad_settings_are_refused():
    t = np.random.default_rng(0).normal(size=(10, 9))
    figures = surface_error_figures(t, t, np.ones((9, 3)))
    assert figures["ao_rms"] == 0 and figures["points"] == 10
    with pytest.raises(ValueError, match="surface-error points"):
        SurfaceErrorSettings(0)
    with pytest.raises(ValueError, match="rays"):
        SurfaceErrorSettings(10, reference_rays=0)

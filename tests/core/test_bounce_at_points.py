"""The last bounce gathered at points outside G (texel samples): core/bake/bounce_at_points.py."""

import numpy as np
import pytest

from shprt_addon.core.bake.bounce_at_points import gather_at_points
from shprt_addon.core.bake.bounces import BounceSettings, GatherPoints, SurfaceAlbedo, bake_with_bounces
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene

from test_bounces import open_box_scene

#: Gathering the vertices' total with N - 1 bounces once equals gathering N bounces one by one,
#: up to float64 summation order (the gather is linear): ~1e-16 relative per term.
LINEARITY_TOLERANCE = 1e-12


def scene(albedo_scale=1.0):
    v, t, n, albedo, targets = open_box_scene()
    points = GatherPoints(v, n, t)
    surface = SurfaceAlbedo(np.repeat(albedo[:, None, :], 3, axis=1) * albedo_scale)
    return v, t, n, targets, points, surface, EmbreeOccluder(TriangleScene(v, t))


@pytest.mark.parametrize("bounces", [1, 2, 3])
def test_one_gather_of_the_vertices_n_minus_1_total_is_the_vertex_bake_with_n(bounces):
    v, t, n, targets, points, surface, occluder = scene()
    settings = TransferSettings(bands=3, rays=64)
    whole = bake_with_bounces(points, targets, occluder, settings, BounceSettings(bounces), surface)
    sources = bake_with_bounces(points, 0, occluder, settings, BounceSettings(bounces - 1), surface,
                                all_rows=True).sources
    # The baked points themselves, traced with their own indices: the vertex bake's rays.
    at = gather_at_points(v[:targets], n[:targets], occluder, settings, sources, surface, np.arange(targets))
    assert np.array_equal(at.direct, whole.direct)
    scale = np.abs(whole.total).max()
    assert np.abs(at.total - whole.total).max() < LINEARITY_TOLERANCE * scale
    assert np.abs(at.total - at.direct[:, :, None]).max() > 0.02       # the bounces are there
    # Per-bounce energy: layer b of the points is the gather of the vertices' layer b - 1.
    assert at.energy.shape == (bounces + 1, targets, 3)
    assert np.abs(at.energy - whole.bounce_energy).max() < LINEARITY_TOLERANCE * scale
    assert np.abs(at.energy.sum(axis=0) - at.total[:, 0, :]).max() < LINEARITY_TOLERANCE * scale


def test_albedo_zero_gives_the_shadow_bake_exactly_with_surface_normals():
    v, t, n, targets, points, surface, occluder = scene(albedo_scale=0.0)
    settings = TransferSettings(bands=3, rays=32)
    sources = bake_with_bounces(points, 0, occluder, settings, BounceSettings(1), surface, all_rows=True).sources
    rng = np.random.default_rng(3)
    tilted = n[:targets] + 0.6 * rng.normal(size=(targets, 3))
    tilted /= np.linalg.norm(tilted, axis=1, keepdims=True)
    indices = 10 ** 6 + 7 * np.arange(targets)
    shadow = bake_transfer(v[:targets], tilted, occluder, settings, indices=indices, surface_normals=n[:targets])
    at = gather_at_points(v[:targets], tilted, occluder, settings, sources, surface, indices,
                          surface_normals=n[:targets], rays_per_block=32 * 5, workers=2)
    assert np.array_equal(at.direct, shadow)
    for c in range(3):
        assert np.array_equal(at.total[:, :, c], shadow)


def test_same_bits_in_any_blocks_and_threads():
    v, t, n, targets, points, surface, occluder = scene()
    settings = TransferSettings(bands=3, rays=32)
    sources = bake_with_bounces(points, 0, occluder, settings, BounceSettings(2), surface, all_rows=True).sources
    a = gather_at_points(v[:targets], n[:targets], occluder, settings, sources, surface, np.arange(targets) + 99)
    b = gather_at_points(v[:targets], n[:targets], occluder, settings, sources, surface, np.arange(targets) + 99,
                         rays_per_block=32 * 3, workers=1)
    assert np.array_equal(a.total, b.total) and np.array_equal(a.energy, b.energy)

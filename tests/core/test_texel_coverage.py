"""Texel coverage (core/texels/coverage.py) against the brute-force clipper, and dilation's rings."""

import numpy as np
import pytest

from shprt_addon.core.texels.coverage import (covered_mask, rasterise_tiles, sample_offsets, check_resolution,
                                              check_uv_range)
from shprt_addon.core.texels.dilation import apply_sources, default_dilation, dilation_sources
from shprt_addon.reference.texel_coverage_reference import reference_samples

#: Barycentrics from the fast path and the reference differ only by rounding.
BARYCENTRIC_TOLERANCE = 1e-9


def random_uv_triangles(count, seed, thin=False):
    rng = np.random.default_rng(seed)
    tris = rng.uniform(0.02, 0.98, size=(count, 3, 2))
    if thin:
        # slivers far thinner than a texel: two corners almost on top of each other
        tris[:, 2] = tris[:, 1] + rng.normal(scale=1e-3, size=(count, 2))
    return tris


def fast_samples(tris, width, height, samples, tile_rows=None):
    out = {}
    for tile in rasterise_tiles(tris, width, height, samples, tile_rows=tile_rows):
        for texel, number, tri, bary in zip(tile.sample_texel, tile.sample_number, tile.triangle,
                                            tile.barycentrics):
            out.setdefault(int(texel), []).append((int(number), int(tri), bary))
    return out


@pytest.mark.parametrize("seed, thin, samples, size", [(0, False, 1, (13, 11)), (1, False, 4, (16, 16)),
                                                        (2, True, 3, (20, 9)), (3, True, 1, (7, 23))])
def test_coverage_matches_the_brute_force_clipper(seed, thin, samples, size):
    tris = random_uv_triangles(6, seed, thin)
    width, height = size
    fast = fast_samples(tris, width, height, samples, tile_rows=3)       # several tiles on purpose
    slow = reference_samples(tris, width, height, sample_offsets(samples))
    assert sorted(fast) == sorted(slow)
    for texel in slow:
        assert [(n, t) for n, t, _ in fast[texel]] == [(n, t) for n, t, _ in slow[texel]], texel
        for (_, _, a), (_, _, b) in zip(fast[texel], slow[texel]):
            np.testing.assert_allclose(a, b, atol=BARYCENTRIC_TOLERANCE)


def test_thin_triangle_keeps_every_texel_it_crosses():
    # a sliver 1/100 of a texel wide across a 32 x 32 grid: its centre line crosses 32+ texels
    tris = np.array([[[0.01, 0.5], [0.99, 0.5], [0.99, 0.5 + 0.01 / 32]]])
    mask = covered_mask(rasterise_tiles(tris, 32, 32), 32, 32)
    assert mask[16, 0:32].all() and mask.sum() == 32


def test_tiles_do_not_change_the_samples():
    tris = random_uv_triangles(20, 7)
    assert fast_samples(tris, 40, 37, 4, tile_rows=1).keys() == fast_samples(tris, 40, 37, 4).keys()
    a, b = fast_samples(tris, 40, 37, 4, tile_rows=5), fast_samples(tris, 40, 37, 4)
    for texel in a:
        assert [(n, t) for n, t, _ in a[texel]] == [(n, t) for n, t, _ in b[texel]]


def test_barycentrics_reproduce_the_sample_point_inside_and_clamp_outside():
    tris = random_uv_triangles(4, 11)
    for tile in rasterise_tiles(tris, 24, 24, 1):
        corners = tris[tile.triangle] * 24
        point = np.einsum("nk,nkj->nj", tile.barycentrics, corners)
        assert np.all(tile.barycentrics >= -1e-12) and np.allclose(tile.barycentrics.sum(axis=1), 1)
        centre = np.column_stack([tile.sample_texel % 24 + 0.5, tile.sample_texel // 24 + 0.5])
        # the triangle touches the square, so its nearest point is no farther than the square's corners
        assert np.all(np.linalg.norm(point - centre, axis=1) <= np.sqrt(0.5) + 1e-9)


def test_weights_sum_to_one_per_texel():
    tris = random_uv_triangles(10, 5)
    for tile in rasterise_tiles(tris, 30, 30, 5):
        sums = np.bincount(np.searchsorted(tile.texels, tile.sample_texel), weights=tile.weight)
        np.testing.assert_allclose(sums, 1.0)


def test_overlapping_uvs_are_reported_and_adjacent_ones_are_not():
    quad = np.array([[[0.1, 0.1], [0.9, 0.1], [0.9, 0.9]], [[0.1, 0.1], [0.9, 0.9], [0.1, 0.9]]])
    overlaps = np.concatenate([t.overlaps for t in rasterise_tiles(quad, 32, 32)])
    assert overlaps.shape[0] == 0
    mirrored = np.concatenate([quad, quad[:1]])          # triangle 2 lies on triangle 0
    overlaps = np.unique(np.concatenate([t.overlaps for t in rasterise_tiles(mirrored, 32, 32)]), axis=0)
    assert overlaps.tolist() == [[0, 2]]


def test_resolution_and_uv_range_checks():
    for bad in (0, 65536, 1.5, -3):
        with pytest.raises(ValueError, match="from 1 to 65535"):
            check_resolution(bad, 4)
    assert check_resolution(4096, 4096) == (4096, 4096)
    assert check_uv_range(np.array([[0.0, 1.0], [0.5, 0.5]])) is None
    assert "outside [0, 1]" in check_uv_range(np.array([[1.5, 0.2], [0.5, 0.5]]))


def chebyshev_to_nearest(covered):
    ys, xs = np.nonzero(covered)
    h, w = covered.shape
    gy, gx = np.mgrid[0:h, 0:w]
    return np.max(np.abs(np.stack([gy[..., None] - ys, gx[..., None] - xs])), axis=0).min(axis=-1)


@pytest.mark.parametrize("pixels", [0, 1, 3])
def test_dilation_fills_exactly_the_ring_from_the_nearest_covered_texel(pixels):
    tris = random_uv_triangles(3, 21)
    covered = covered_mask(rasterise_tiles(tris, 40, 30), 40, 30)
    source = dilation_sources(covered, pixels)
    distance = chebyshev_to_nearest(covered)
    assert np.all((source >= 0) == (distance <= pixels))        # no covered texel or ring texel is empty
    flat = np.arange(covered.size).reshape(covered.shape)
    assert np.all(source[covered] == flat[covered])             # covered texels keep their own value
    filled = source >= 0
    sy, sx = np.divmod(source[filled], 40)
    gy, gx = np.nonzero(filled)
    assert np.all(covered.ravel()[source[filled]])
    # the texel taken from is a nearest covered texel (Chebyshev distance)
    assert np.all(np.maximum(np.abs(sy - gy), np.abs(sx - gx)) == distance[filled])
    values = np.arange(covered.size, dtype=np.float64)[:, None] * covered.ravel()[:, None]
    dilated = apply_sources(values, source)
    assert np.all(dilated[filled.ravel(), 0] == source[filled])


def test_default_dilation_grows_with_the_resolution():
    assert default_dilation(64, 64) == 2 and default_dilation(4096, 1024) == 16


@pytest.mark.parametrize("pixels, level", [(1, 1), (3, 2), (7, 3)])
def test_a_margin_keeps_the_mip_levels_it_covers_free_of_empty_texels(pixels, level):
    """A 2^L x 2^L box (mip level L) that holds a covered texel is wholly filled once islands grow by
    2^L - 1 texels (the box's farthest texel is that far away); with no margin it is not."""
    tris = random_uv_triangles(5, 31)
    size = 64
    covered = covered_mask(rasterise_tiles(tris, size, size), size, size)
    block = 2 ** level

    def boxes(mask):
        return mask.reshape(size // block, block, size // block, block).transpose(0, 2, 1, 3).reshape(
            size // block, size // block, -1)
    touched = boxes(covered).any(axis=-1)
    assert boxes(dilation_sources(covered, pixels) >= 0)[touched].all()
    assert not boxes(dilation_sources(covered, 0) >= 0)[touched].all()

"""The texel maps' neighbour filter (core/texels/texel_denoise.py): which texels are neighbours, what it
keeps exactly, what it removes, and what it must not mix (two UV islands side by side in the map)."""

import numpy as np

from shprt_addon.core.bake.transfer import AO_NORMALISER
from shprt_addon.core.texels.texel_denoise import denoise_texels, grid_pairs

#: float64 rounding of weighted means.
ROUNDING = 1e-12
RAYS = 64


def covered_grid(width, height, rows=None, columns=None):
    """Flat indices, world positions (1 unit a texel, z = 0) and +Z normals of the covered texels."""
    r, c = np.meshgrid(rows if rows is not None else np.arange(height),
                       columns if columns is not None else np.arange(width), indexing="ij")
    index = (r * width + c).ravel()
    order = np.argsort(index)
    positions = np.stack([c.ravel(), r.ravel(), np.zeros(r.size)], axis=1).astype(float)[order]
    return index[order], positions, np.tile([0.0, 0.0, 1.0], (index.size, 1))


def transfer_with_ao(ao, k=9):
    return np.repeat((np.asarray(ao, float) * AO_NORMALISER)[:, None], k, axis=1)


def test_neighbours_are_the_covered_texels_of_each_3x3_block():
    index, _, _ = covered_grid(3, 3)
    i, j = grid_pairs(index, 3, 3)
    pairs = set(zip(i.tolist(), j.tolist()))
    assert {b for a, b in pairs if a == 4} == {0, 1, 2, 3, 5, 6, 7, 8}      # the centre: all eight
    assert {b for a, b in pairs if a == 0} == {1, 3, 4}                     # a corner: three
    assert all((b, a) in pairs for a, b in pairs)                           # both ways
    keys = i * 9 + j
    assert np.array_equal(keys, np.unique(keys))                            # sorted by i then j, once each


def test_a_row_end_is_not_next_to_the_next_rows_start_and_uncovered_texels_are_nobodys():
    width = 4
    index = np.array([3, 4, 14])          # (0, 3), (1, 0) are flat neighbours only; (3, 2) is alone
    i, j = grid_pairs(index, width, 4)
    assert i.size == 0 and j.size == 0
    index, _, _ = covered_grid(4, 1)
    i, j = grid_pairs(index, 4, 1)
    assert set(zip(i.tolist(), j.tolist())) == {(0, 1), (1, 0), (1, 2), (2, 1), (2, 3), (3, 2)}


def test_a_constant_map_is_kept_exactly():
    index, positions, normals = covered_grid(16, 12)
    values = transfer_with_ao(np.full(index.size, 0.6))
    np.testing.assert_allclose(denoise_texels(values, positions, normals, index, 16, 12, RAYS), values,
                               rtol=0, atol=ROUNDING)


def test_noise_on_a_smooth_map_falls():
    """Independent noise of the 64-ray size on a constant AO: the 3 x 3 filter removes much of it."""
    index, positions, normals = covered_grid(32, 32)
    noisy = 0.8 + np.random.default_rng(0).normal(0, 0.01, index.size)
    filtered = denoise_texels(transfer_with_ao(noisy), positions, normals, index, 32, 32, RAYS)[:, 0] / AO_NORMALISER
    assert np.sqrt(np.mean((filtered - 0.8) ** 2)) < 0.6 * 0.01


def test_two_islands_side_by_side_in_the_map_are_not_mixed():
    """Columns 0-7 and 8-15 of the map are two UV islands: neighbours in the map, 100 units apart in the
    world, with AO 0.9 and 0.88 (within the noise): each keeps its own."""
    index, positions, normals = covered_grid(16, 8)
    right = positions[:, 0] >= 8
    positions[right, 1] += 100.0
    ao = np.where(right, 0.88, 0.9)
    filtered = denoise_texels(transfer_with_ao(ao), positions, normals, index, 16, 8, RAYS)[:, 0] / AO_NORMALISER
    np.testing.assert_allclose(filtered, ao, atol=1e-9)


def test_a_contact_shadows_edge_survives_and_zero_normals_take_no_neighbour():
    index, positions, normals = covered_grid(20, 10)
    ao = np.where(positions[:, 0] < 10, 1.0, 0.4)
    filtered = denoise_texels(transfer_with_ao(ao), positions, normals, index, 20, 10, RAYS)[:, 0] / AO_NORMALISER
    assert np.max(np.abs(filtered - ao)) < 0.01
    noisy = 0.7 + np.random.default_rng(2).normal(0, 0.02, index.size)
    normals[5] = 0.0                       # a texel whose samples all failed: it stays as traced
    filtered = denoise_texels(transfer_with_ao(noisy), positions, normals, index, 20, 10, RAYS)[:, 0] / AO_NORMALISER
    assert filtered[5] == noisy[5]

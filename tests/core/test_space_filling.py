"""core/sampling/space_filling.py: the Hilbert index against the one-point loop, and the order's locality."""

import numpy as np

from shprt_addon.core.sampling.space_filling import hilbert_index, hilbert_order


def _xy2d(n, x, y):
    """The textbook one-point Hilbert index (x, y in [0, n), n a power of two)."""
    d, s = 0, n // 2
    while s > 0:
        rx = 1 if x & s else 0
        ry = 1 if y & s else 0
        d += s * s * ((3 * rx) ^ ry)
        if ry == 0:
            if rx == 1:
                x, y = s - 1 - (x % s), s - 1 - (y % s)
            else:
                x, y = x % s, y % s
            x, y = y, x
        else:
            x, y = x % s, y % s
        s //= 2
    return d


def test_every_cell_of_a_small_grid_matches_the_one_point_loop():
    bits = 4
    n = 1 << bits
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    got = hilbert_index(ix.ravel(), iy.ravel(), bits)
    expected = [_xy2d(n, int(x), int(y)) for x, y in zip(ix.ravel(), iy.ravel())]
    assert got.tolist() == expected
    assert sorted(got.tolist()) == list(range(n * n))        # a bijection onto 0 .. n^2 - 1


def test_random_cells_of_the_full_grid_match_the_one_point_loop():
    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 1 << 16, 500), rng.integers(0, 1 << 16, 500)
    assert hilbert_index(x, y).tolist() == [_xy2d(1 << 16, int(a), int(b)) for a, b in zip(x, y)]


def test_consecutive_cells_of_the_curve_are_neighbours():
    """The curve's defining property: index k and k + 1 are side by side (distance 1)."""
    bits = 5
    n = 1 << bits
    ix, iy = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    order = np.argsort(hilbert_index(ix.ravel(), iy.ravel(), bits))
    steps = np.abs(np.diff(ix.ravel()[order])) + np.abs(np.diff(iy.ravel()[order]))
    assert np.all(steps == 1)


def test_the_order_is_a_permutation_and_shortens_the_path_through_a_disk():
    rng = np.random.default_rng(0)
    r, phi = np.sqrt(rng.random(256)), 2 * np.pi * rng.random(256)
    x, y = r * np.cos(phi), r * np.sin(phi)
    order = hilbert_order(x, y)
    assert sorted(order.tolist()) == list(range(256))
    path = lambda p: np.hypot(np.diff(x[p]), np.diff(y[p])).sum()
    assert path(order) < 0.25 * path(np.arange(256))         # random order: ~4x longer at 256 points

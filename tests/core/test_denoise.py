"""The neighbour filter (core/bake/denoise.py): what it keeps exactly, what it removes, what it must not blur."""

import numpy as np

from shprt_addon.core.bake.denoise import denoise_transfer, one_ring_pairs
from shprt_addon.core.bake.transfer import AO_NORMALISER

#: float64 rounding of weighted means.
ROUNDING = 1e-12
RAYS = 64


def flat_grid(n=20):
    """(positions, normals (+Z), triangles) of an n x n grid of unit quads."""
    xs = np.arange(n + 1, dtype=float)
    x, y = np.meshgrid(xs, xs)
    p = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    t = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return p, np.tile([0, 0, 1.0], (p.shape[0], 1)), t


def transfer_with_ao(ao, k=9):
    """(p, k): T_0 giving AO ``ao``, the other coefficients a copy of it (the filter treats all alike)."""
    t = np.repeat((np.asarray(ao, float) * AO_NORMALISER)[:, None], k, axis=1)
    return t


def test_pairs_are_the_one_ring_once_each_way():
    i, j = one_ring_pairs(np.array([[0, 1, 2], [1, 3, 2], [2, 3, -1]]), 4)
    assert set(zip(i.tolist(), j.tolist())) == {(0, 1), (1, 0), (0, 2), (2, 0), (1, 2), (2, 1), (1, 3), (3, 1),
                                                (2, 3), (3, 2)}


def test_a_constant_transfer_is_kept_exactly():
    p, n, t = flat_grid()
    values = transfer_with_ao(np.full(p.shape[0], 0.7))
    np.testing.assert_allclose(denoise_transfer(values, p, n, t, RAYS), values, rtol=0, atol=ROUNDING)


def test_noise_on_a_smooth_field_falls():
    """Independent noise of the 64-ray size on a constant AO of 0.8: the filter removes a good part of it."""
    p, n, t = flat_grid()
    rng = np.random.default_rng(0)
    noisy = 0.8 + rng.normal(0, 0.01, p.shape[0])
    filtered = denoise_transfer(transfer_with_ao(noisy), p, n, t, RAYS)[:, 0] / AO_NORMALISER
    assert np.sqrt(np.mean((filtered - 0.8) ** 2)) < 0.7 * 0.01


def test_a_contact_shadows_edge_survives():
    """A sharp AO step 1 -> 0.4 (a contact shadow's border): far beyond the noise, so neighbours across it
    get almost no weight, and the step stays within 0.01."""
    p, n, t = flat_grid()
    ao = np.where(p[:, 0] < 10, 1.0, 0.4)
    filtered = denoise_transfer(transfer_with_ao(ao), p, n, t, RAYS)[:, 0] / AO_NORMALISER
    assert np.max(np.abs(filtered - ao)) < 0.01


def test_a_crease_is_not_mixed():
    """Two grids meeting at 90 degrees, sharing their border vertices' triangles through a strip whose
    points face either way: values on each side stay their own."""
    p, n, t = flat_grid(10)
    upright = p.copy()
    upright[:, 2], upright[:, 1] = p[:, 1], 0.0          # the second grid stands up along y = 0
    positions = np.vstack([p, upright])
    normals = np.vstack([n, np.tile([0, -1.0, 0], (p.shape[0], 1))])
    offset = p.shape[0]
    # A strip of triangles joining the first grid's row y = 0 with the second grid's row z = 1.
    row_a = np.arange(11)
    row_b = offset + 11 + np.arange(11)
    strip = np.concatenate([np.stack([row_a[:-1], row_a[1:], row_b[:-1]], 1),
                            np.stack([row_a[1:], row_b[1:], row_b[:-1]], 1)])
    triangles = np.vstack([t, t + offset, strip])
    ao = np.r_[np.full(p.shape[0], 0.9), np.full(p.shape[0], 0.88)]   # within the noise, but 90 degrees apart
    filtered = denoise_transfer(transfer_with_ao(ao), positions, normals, triangles, RAYS)[:, 0] / AO_NORMALISER
    np.testing.assert_allclose(filtered, ao, atol=1e-9)


def test_filter_is_deterministic():
    p, n, t = flat_grid()
    values = transfer_with_ao(0.5 + np.random.default_rng(1).normal(0, 0.02, p.shape[0]))
    assert np.array_equal(denoise_transfer(values, p, n, t, RAYS), denoise_transfer(values, p, n, t, RAYS))


def test_the_fast_filter_gives_the_references_bits():
    """core/bake/denoise.py's component-by-component sums against reference/neighbour_filter_reference.py's
    np.sum over (m, 3) rows: the same bits, on a bumpy, noisy grid (and with given spacing, as texels use)."""
    from shprt_addon.core.bake.denoise import neighbour_filter
    from shprt_addon.reference.neighbour_filter_reference import reference_neighbour_filter
    rng = np.random.default_rng(7)
    p, n, tris = flat_grid(24)
    p = p + rng.normal(scale=0.1, size=p.shape)
    n = n + rng.normal(scale=0.2, size=n.shape)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = transfer_with_ao(rng.uniform(0, 1, p.shape[0])) * rng.uniform(0.9, 1.1, (p.shape[0], 9))
    i, j = one_ring_pairs(tris, p.shape[0])
    for spacing in (None, rng.uniform(0.5, 2.0, p.shape[0])):
        for passes in (1, 2):
            fast = neighbour_filter(t, p, n, i, j, RAYS, passes=passes, spacing=spacing)
            slow = reference_neighbour_filter(t, p, n, i, j, RAYS, passes=passes, spacing=spacing)
            assert fast.tobytes() == slow.tobytes()

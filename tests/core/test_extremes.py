"""The transfer bake at its extremes: ray counts, ray offsets, and the float32 range of Embree.

Not repeated here (they have their own tests): the SH basis at the poles, denormal
and float32 directions (test_sh_basis.py), scales 1e-4 .. 1e5 and bands 1 .. 5
(test_transfer.py), the 1e5 sun's ringing (test_sh_convolution.py), degenerate
quantizers (test_compression.py, test_quantizers.py).
"""

import math

import numpy as np
import pytest

from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.core.sh.convolution import clamped_cosine_coefficients
from shprt_addon.core.bake.transfer import FLOAT32_OFFSET_ULPS, RAY_OFFSET_FRACTION, TransferSettings, bake_transfer
from shprt_addon.core.sampling.hemisphere import SAMPLERS
from shprt_addon.raytrace.triangle_scene import TriangleScene, merge_triangle_sets
from shprt_addon.reference.brute_force_occluder import BruteForceOccluder
from bake_meshes import ROUNDING, Y00_PI, closed_box, embree, grid, parallel_square_form_factor, soup

#: 1, 2 and 3 (a prime: the stratified grid is then 1 x 3) rays per vertex, and the
#: high counts where the fixed-point grid is coarsest (2^-36 at 16384 rays).
RAY_COUNTS = [1, 2, 3, 4096, 16384]


def free_points(count, seed):
    """Points far above a small plane, with normals in every direction: nothing can occlude them."""
    v, t = grid(1.0)
    normals = normalise_directions(np.random.default_rng(seed).normal(size=(count, 3)))
    points = np.tile([0.0, 0.0, 1e6], (count, 1))
    return points, normals, embree(np.vstack([v, [[0.0, 0.0, 1e6]]]), t)


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("rays", RAY_COUNTS)
def test_any_ray_count_is_exact_open_zero_closed_and_bounded(rays, sampler):
    """At 1, 2, 3, 4096 and 16384 rays: an unoccluded point gets exactly A_l Y_lm(n) (the estimator's
    correction makes the ray count irrelevant there), a point inside a closed box exactly 0, and a point
    in a triangle soup finite values with 0 <= T_0 <= pi Y00 (T_0 is pi Y00 times a visible fraction)."""
    few = rays < 1000                    # fewer points at high ray counts: the test stays light
    points, normals, occluder = free_points(30 if few else 6, rays)
    np.testing.assert_allclose(bake_transfer(points, normals, occluder, TransferSettings(rays=rays, sampler=sampler)),
                               clamped_cosine_coefficients(normals, 3), rtol=0, atol=ROUNDING)
    v, t = closed_box()
    rng = np.random.default_rng(rays + 1)
    count = 20 if few else 4
    inside = bake_transfer(rng.uniform(-0.5, 0.5, (count, 3)), normalise_directions(rng.normal(size=(count, 3))),
                           embree(v, t), TransferSettings(rays=rays, sampler=sampler))
    assert np.all(inside == 0.0)
    v, t = soup(40, 5)
    count = 200 if few else 20
    got = bake_transfer(rng.uniform(-1, 1, (count, 3)), normalise_directions(rng.normal(size=(count, 3))),
                        embree(v, t), TransferSettings(rays=rays, sampler=sampler))
    assert np.all(np.isfinite(got))
    assert got[:, 0].min() >= 0.0 and got[:, 0].max() <= Y00_PI * (1 + ROUNDING)
    assert 0.05 < got[:, 0].mean() / Y00_PI < 0.95, "the soup must occlude some rays, not all"


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_one_ray_gives_all_or_nothing(sampler):
    """With one ray a point is either unoccluded or not, and the estimator says so exactly: its transfer is
    exactly 0 or exactly the open transfer A_l Y_lm(n), never a one-ray projection of the basis."""
    v, t = soup(40, 5)
    rng = np.random.default_rng(7)
    normals = normalise_directions(rng.normal(size=(300, 3)))
    got = bake_transfer(rng.uniform(-1, 1, (300, 3)), normals, embree(v, t), TransferSettings(rays=1, sampler=sampler))
    zero = np.all(got == 0.0, axis=1)
    open_ = np.all(np.abs(got - clamped_cosine_coefficients(normals, 3)) <= ROUNDING, axis=1)
    assert np.all(zero | open_)
    assert zero.sum() > 30 and open_.sum() > 30, "both outcomes must occur"


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("rays", [4096, 16384])
def test_many_rays_converge_to_the_roof_form_factor(rays, sampler):
    """At 4096 and 16384 rays the AO under a square roof is 1 - F (Howell's form factor) within 3 standard
    errors of an independent-ray estimate, sqrt(p (1 - p) / N): the fixed-point sums lose nothing at high
    ray counts."""
    v, t = grid(0.5, 1, z=0.3)
    got = bake_transfer(np.zeros((1, 3)), [[0.0, 0.0, 1.0]], embree(v, t), TransferSettings(rays=rays, sampler=sampler))
    expected = 1 - parallel_square_form_factor(0.5, 0.3)
    assert abs(got[0, 0] / Y00_PI - expected) < 3 * math.sqrt(expected * (1 - expected) / rays)


def tilted_plane(seed=0, segments=16):
    """An off-centre plane in a random orientation (no coordinate exact in float32) and 400 points on it."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    v, t = grid(1.0, segments)
    v = v @ q.T + [0.3, -0.7, 0.2]
    on = t[rng.integers(0, len(t), 400)]
    points = np.einsum("ij,ijk->ik", rng.dirichlet([1, 1, 1], 400), v[on])
    return v, t, points, np.tile(q @ [0.0, 0.0, 1.0], (400, 1))


#: Ray offsets (fractions of the points' spacing, here the scene's diagonal, with the
#: float32 floor switched off) that must show no acne: 1e-7 is about one float32 ulp
#: of a coordinate of the scene's size (after centring).
CLEAN_OFFSETS = [1e-7, 1e-6, 1e-5, RAY_OFFSET_FRACTION]
#: The float32 floor alone (offset fraction 0): clean from one ulp of the point's
#: largest coordinate (measured: 52% of points darkened at 0 ulps, 18% at 1/8, 6% at
#: 1/4, 0.5% at 1/2, none at 1 and up); the default FLOAT32_OFFSET_ULPS is 2.
CLEAN_ULPS = [1.0, FLOAT32_OFFSET_ULPS, 32.0]


def test_self_shadow_acne_starts_only_below_float32_precision():
    """A flat, tilted plane can only shadow itself through rounding: with the ray origin lifted by 1e-7 of
    the diagonal or more, or by one float32 ulp of the point's coordinates or more, none of 400 random points
    on it is darkened; with no lift at all, or 1e-9 of the diagonal, or a quarter ulp, rays start below the
    float32 surface and many points are (measured: 52%, 30% and 6% of them). The default lift (the larger of
    RAY_OFFSET_FRACTION of the spacing and FLOAT32_OFFSET_ULPS ulps) is clean with a wide margin, and so is
    the floor alone."""
    v, t, points, normals = tilted_plane()
    occluder = embree(v, t)

    def darkened(offset, ulps=0.0):
        got = bake_transfer(points, normals, occluder,
                            TransferSettings(rays=64, offset_fraction=offset, offset_ulps=ulps))
        return float(np.mean(got[:, 0] < Y00_PI * (1 - 1e-9)))

    for offset in CLEAN_OFFSETS:
        assert darkened(offset) == 0.0, offset
    for ulps in CLEAN_ULPS:
        assert darkened(0.0, ulps) == 0.0, ulps
    assert darkened(0.0) > 0.2 and darkened(1e-9) > 0.1 and darkened(0.0, 0.25) > 0.02
    assert darkened(RAY_OFFSET_FRACTION, FLOAT32_OFFSET_ULPS) == 0.0


@pytest.mark.parametrize("exponent", [-40, 40])
def test_scales_within_embrees_float32_range_are_bit_identical(exponent):
    """A scene 2^-40 (1e-12) or 2^40 (1e12) times the unit one bakes to the same bits (scaling by a power of
    two is exact everywhere), extending test_transfer's 2^-10 and 2^13 to the edges of what Embree can do."""
    v, t = soup(40, 11)
    rng = np.random.default_rng(12)
    points, normals = rng.uniform(-1, 1, (60, 3)), normalise_directions(rng.normal(size=(60, 3)))
    s, settings = 2.0 ** exponent, TransferSettings(rays=64)
    assert np.array_equal(bake_transfer(points, normals, embree(v, t), settings),
                          bake_transfer(points * s, normals, embree(v * s, t), settings))


@pytest.mark.parametrize("exponent", [-50, 50])
def test_scales_beyond_embrees_float32_range_bake_as_the_unit_scene(exponent):
    """At 2^-50 (9e-16) and 2^50 (1e15) the scene is still far inside float32's range (1e-38 .. 3e38), and
    the brute-force back end bakes it bit-identically to the unit scene; so does Embree, since its scene and
    rays are scaled by a power of two to a unit diagonal (raytrace/triangle_scene.py: to_unit) — before
    that, Embree's float32 terms, cubic in the coordinates, overflowed beyond ~5e12 (every ray missed)
    and flushed to zero below ~1e-13."""
    v, t = soup(40, 11)
    rng = np.random.default_rng(12)
    points, normals = rng.uniform(-1, 1, (20, 3)), normalise_directions(rng.normal(size=(20, 3)))
    s, settings = 2.0 ** exponent, TransferSettings(rays=64)
    unit = bake_transfer(points, normals, embree(v, t), settings)
    reference = bake_transfer(points * s, normals, BruteForceOccluder(TriangleScene(v * s, t)), settings)
    assert np.array_equal(reference, bake_transfer(points, normals, BruteForceOccluder(TriangleScene(v, t)), settings))
    assert np.array_equal(bake_transfer(points * s, normals, embree(v * s, t), settings), unit)


#: A vertex's AO may move by this much when far geometry joins the bake: the float32
#: frame then spans 10 km, so the small scene's triangles are rounded to 0.5 mm and its
#: lift has a 1 mm floor (FLOAT32_OFFSET_ULPS); that moves a few grazing rays, no more.
FAR_GEOMETRY_AO_CHANGE = 0.05


def test_far_geometry_does_not_change_a_small_scene():
    """A 2 x 2 grid under a 0.4 box, its vertices baked with their spacing, alone and with a 1 cm triangle 10 km
    away: no vertex's AO moves by FAR_GEOMETRY_AO_CHANGE (with the old lift, 1e-5 of the bake's diagonal =
    14 cm, the points under the box started inside it and went black)."""
    from shprt_addon.core.bake.geometry import TriangleShapes, vertex_spacing
    gv, gt = grid(1.0, 16)
    bv, bt = closed_box(0.2)
    v, t = merge_triangle_sets([(gv, gt), (bv + [0.0, 0.0, 0.25], bt)])
    spacing = vertex_spacing(gt, TriangleShapes(gv, gt), len(gv))
    normals = np.tile([0.0, 0.0, 1.0], (len(gv), 1))
    settings = TransferSettings(rays=128)
    alone = bake_transfer(gv, normals, embree(v, t), settings, spacing=spacing)[:, 0] / Y00_PI
    far_v, far_t = merge_triangle_sets([(v, t), (np.array([[1e4, 0, 0], [1e4 + 0.01, 0, 0], [1e4, 0.01, 0]]),
                                                 [[0, 1, 2]])])
    beside = bake_transfer(gv, normals, embree(far_v, far_t), settings, spacing=spacing)[:, 0] / Y00_PI
    assert alone.min() < 0.5, "the box must shadow the grid"
    assert np.abs(beside - alone).max() < FAR_GEOMETRY_AO_CHANGE


#: A floor vertex of a closed box of separate planes sees nothing; 256 rays resolve 0.004.
CLOSED_BOX_AO = 0.01


def test_a_wall_one_ulp_inside_a_floor_border_does_not_leak():
    """A closed box of six separate planes, its x = 0 wall standing one float32 ulp inside the floor's border
    (as a wall turned into place by a rotation lands in Embree's frame): the floor's border points, moved
    towards their own faces (``inward``), see nothing (AO < CLOSED_BOX_AO); without the move their origins
    sit behind that wall and half their hemisphere leaks out through the seam (measured: AO 0.50; asserted:
    the six-wall room of issue 12 in miniature)."""
    from shprt_addon.core.bake.geometry import TriangleShapes, towards_own_faces, vertex_spacing
    square, t = grid(1.0, 8)                                       # z = 0, x and y in [-1, 1]
    floor = square + [1.0, 0.0, 0.0]                               # x in [0, 2]
    def turned(axes, shift):
        return square[:, axes] + shift
    others = [turned([2, 1, 0], [0.0, 0.0, 1.0]),                  # the x = 0 wall
              turned([2, 1, 0], [2.0, 0.0, 1.0]),                  # x = 2
              square + [1.0, 0.0, 2.0],                            # the roof, z = 2
              turned([0, 2, 1], [1.0, -1.0, 1.0]), turned([0, 2, 1], [1.0, 1.0, 1.0])]   # y = -1, 1
    scene = TriangleScene(*merge_triangle_sets([(floor, t)] + [(v, t) for v in others]))
    ulp = float(np.spacing(np.float32(abs((0.0 - scene.centre[0]) * scene.to_unit)))) / scene.to_unit
    others[0][:, 0] = ulp
    occluder = embree(*merge_triangle_sets([(floor, t)] + [(v, t) for v in others]))
    border = np.flatnonzero((floor[:, 0] == 0.0) & (np.abs(floor[:, 1]) < 0.8))
    normals = np.tile([0.0, 0.0, 1.0], (len(floor), 1))
    spacing = vertex_spacing(t, TriangleShapes(floor, t), len(floor))
    inward = towards_own_faces(floor, normals, t, t, floor, np.ones(len(t), bool))
    settings = TransferSettings(rays=256)
    moved = bake_transfer(floor[border], normals[border], occluder, settings, spacing=spacing[border],
                          inward=inward[border])[:, 0] / Y00_PI
    unmoved = bake_transfer(floor[border], normals[border], occluder, settings,
                            spacing=spacing[border])[:, 0] / Y00_PI
    print(f"floor border AO with the move {moved.min():.3f} .. {moved.max():.3f}, without {unmoved.min():.3f} .. "
          f"{unmoved.max():.3f}")
    assert moved.max() < CLOSED_BOX_AO
    assert unmoved.min() > 0.3, "the leak this guards against must show without the move"

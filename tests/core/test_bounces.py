"""Diffuse bounces (core/bake/bounces.py): against the one-ray-at-a-time reference, and known answers.

Scenes are built from flat square grids, each with its own vertices and one normal, whose
winding normal is that normal (so "front" is the side the normal points to).
"""

import math

import numpy as np
import pytest

from shprt_addon.core.bake.bounces import (BounceSettings, GatherPoints, SurfaceAlbedo, bake_with_bounces,
                                           gather_once, sample_bilinear, trace_gather_direct)
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from shprt_addon.reference.bounce_gather import reference_bounces

from bake_meshes import grid

RED, WHITE, GREY = (0.9, 0.1, 0.1), (0.8, 0.8, 0.8), (0.5, 0.5, 0.5)
#: The fast path lifts ray origins as the shadow pass does (which may differ from the
#: reference's plain lift of offset_fraction * diagonal) and intersects in float32: a
#: grazing ray in a few thousand may hit another triangle. Per point that moves a bounce
#: by at most about 1 / rays of its size; over all points the RMS stays far below that.
REFERENCE_RMS_FRACTION = 2e-3
#: A constant source inside a closed sphere: every ray hits, so one bounce is rho * source
#: up to float64 rounding of rays barycentric sums (barycentrics in float32 sum to 1 within ~1e-7).
CLOSED_TOLERANCE = 1e-6


def square(normal, centre, half, n=3):
    """(vertices, triangles, normal) of a square of half-size ``half`` facing ``normal``."""
    c2 = np.asarray(normal, float) / np.linalg.norm(normal)
    c1 = np.array([0.0, 0.0, 1.0]) if abs(c2[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    c0 = np.cross(c1, c2)
    v, t = grid(half, n)
    positions = np.asarray(centre, float) + v[:, :1] * c0 + v[:, 1:2] * c1
    return positions, t, c2


def open_box_scene():
    """An open-topped box (floor facing in, walls facing out: rays from inside hit their backs,
    one wall red) with a floating grey cube; the cube and the floor are the baked targets."""
    parts = []
    for n in [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]:
        p, t, nn = square(n, np.array([0, 0, 0.7]) + 0.3 * np.array(n, float), 0.3, n=1)
        parts.append((p, t, nn, GREY))
    # The floor and walls stop short of each other: where two separate meshes meet, which one
    # a ray from the seam hits is the shadow pass's business (and its tests'), not the gather's.
    parts.append(square((0, 0, 1), (0, 0, 0.05), 0.9, n=4) + (WHITE,))
    parts.append(square((1, 0, 0), (1, 0, 1), 0.97, n=2) + (RED,))
    for n in [(-1, 0, 0), (0, 1, 0), (0, -1, 0)]:
        parts.append(square(n, np.array([0, 0, 1.0]) + np.array(n, float), 0.97, n=2) + (WHITE,))
    vertices, triangles, normals, albedo, offset = [], [], [], [], 0
    for p, t, n, rgb in parts:
        vertices.append(p)
        triangles.append(t + offset)
        normals.append(np.broadcast_to(n, p.shape))
        albedo.append(np.broadcast_to(rgb, (t.shape[0], 3)))
        offset += p.shape[0]
    targets = sum(p.shape[0] for p, *_ in parts[:7])
    return (np.concatenate(vertices), np.concatenate(triangles), np.concatenate(normals),
            np.concatenate(albedo), targets)


def bake_scene(bounces, albedo_scale=1.0, settings=None, **kwargs):
    v, t, n, albedo, targets = open_box_scene()
    settings = settings or TransferSettings(bands=3, rays=64)
    points = GatherPoints(v, n, t)
    surface = SurfaceAlbedo(np.repeat(albedo[:, None, :], 3, axis=1) * albedo_scale)
    result = bake_with_bounces(points, targets, EmbreeOccluder(TriangleScene(v, t)), settings,
                               BounceSettings(bounces, kwargs.pop("tolerance", 0.0)), surface, **kwargs)
    return result, (v, t, n, albedo, targets), settings


def test_fast_gather_agrees_with_the_one_ray_at_a_time_reference():
    result, (v, t, n, albedo, targets), settings = bake_scene(2)
    expected = reference_bounces(v, t, v, n, t, targets, settings, 2, albedo)
    bounced = expected - expected[:, :, :1] * 0 - np.repeat(result.direct[:, :, None], 3, axis=2)
    assert np.abs(bounced).max() > 0.05                          # the bounces are really there
    rms = np.sqrt(np.mean((result.total - expected) ** 2))
    assert rms < REFERENCE_RMS_FRACTION * np.abs(expected).max()
    assert result.back_points > 0                                # rays from inside hit the walls' backs


def test_direct_part_is_the_shadow_bake_and_albedo_zero_adds_nothing():
    result, (v, t, n, _albedo, targets), settings = bake_scene(3, albedo_scale=0.0)
    shadow = bake_transfer(v[:targets], n[:targets], EmbreeOccluder(TriangleScene(v, t)), settings)
    assert np.array_equal(result.direct, shadow)
    for c in range(3):
        assert np.array_equal(result.total[:, :, c], shadow)
    assert result.bounces_done == 3 and not np.any(result.bounce_energy[1:])


def test_same_seed_same_bits_in_any_blocks_and_threads():
    whole, *_ = bake_scene(2)
    chunked, *_ = bake_scene(2, rays_per_block=64 * 5, workers=2)
    serial, *_ = bake_scene(2, rays_per_block=64 * 3, workers=1)
    assert np.array_equal(whole.total, chunked.total) and np.array_equal(whole.total, serial.total)
    other, *_ = bake_scene(2, settings=TransferSettings(bands=3, rays=64, seed=1))
    assert not np.array_equal(whole.total, other.total)


def test_colour_bleeds_from_the_red_wall_onto_the_white_floor():
    result, (v, t, n, albedo, targets), _ = bake_scene(1)
    floor = np.arange(24, targets)                                # the floor's 5 x 5 vertices
    bounce = result.total[floor, 0, :] - result.direct[floor, 0, None]
    near_red, far = v[floor, 0] > 0.4, v[floor, 0] < -0.4
    assert np.all(bounce[near_red, 0] > bounce[near_red, 1])     # more red than green arrives
    assert np.allclose(bounce[:, 1], bounce[:, 2])                # green and blue alike (grey and white elsewhere)
    redness = bounce[:, 0] / bounce[:, 1]
    assert redness[near_red].mean() > 1.3 * redness[far].mean()   # and more of it near the red wall


def test_tolerance_stops_early_and_says_so():
    result, *_ = bake_scene(8, tolerance=0.2)
    assert result.stopped_early and 1 <= result.bounces_done < 8
    assert result.bounce_energy.shape[0] == result.bounces_done + 1
    full, *_ = bake_scene(result.bounces_done)
    assert np.array_equal(full.total, result.total)


def closed_sphere(subdivisions=12):
    """(vertices, triangles, inward normals) of a UV sphere of radius 1, winding facing in."""
    theta = np.linspace(0, math.pi, subdivisions + 1)
    phi = np.linspace(0, 2 * math.pi, 2 * subdivisions, endpoint=False)
    t_, p_ = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(t_) * np.cos(p_), np.sin(t_) * np.sin(p_), np.cos(t_)], axis=-1).reshape(-1, 3)
    m = 2 * subdivisions
    tris = []
    for i in range(subdivisions):
        for j in range(m):
            a, b = i * m + j, i * m + (j + 1) % m
            c, d = a + m, b + m
            tris += [(a, c, b), (b, c, d)]
    tris = np.array(tris)
    tris = tris[np.linalg.norm(np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]]), axis=1) > 1e-9]
    return v, tris, -v


@pytest.mark.parametrize("a", [0.3, 0.8])
def test_closed_sphere_bounce_n_of_a_constant_source_is_a_to_the_n(a):
    """Inside a closed sphere every ray hits: n bounces of a uniform unit transfer give a^n, and
    their sum approaches the geometric series a / (1 - a)."""
    v, t, n = closed_sphere()
    points = GatherPoints(v, n, t)
    tracer = EmbreeOccluder(TriangleScene(v, t))
    settings = TransferSettings(bands=2, rays=32)
    albedo = SurfaceAlbedo.uniform(t.shape[0], (a, a, a))
    source = np.ones((v.shape[0], 4, 3))
    total = np.zeros_like(source)
    for bounce in range(1, 4):
        source = gather_once(points, tracer, settings, albedo, source)
        assert np.allclose(source, a ** bounce, rtol=CLOSED_TOLERANCE, atol=0)
        total += source
    assert np.allclose(total, a * (1 - a ** 3) / (1 - a), rtol=CLOSED_TOLERANCE)


def test_bad_bounce_settings_are_refused():
    for bad in (-1, 1.5, True, 99):
        with pytest.raises(ValueError, match="bounces"):
            BounceSettings(bad)
    with pytest.raises(ValueError, match="tolerance"):
        BounceSettings(1, -0.1)


def test_albedo_clamps_and_samples_textures_bilinearly():
    image = np.zeros((2, 2, 3))
    image[0, 1] = 1.0                                             # the pixel at u > 0.5, v < 0.5
    assert np.allclose(sample_bilinear(image, np.array([[0.75, 0.25]])), 1.0)
    assert np.allclose(sample_bilinear(image, np.array([[0.5, 0.25]])), 0.5)
    surface = SurfaceAlbedo(np.full((1, 3, 3), 2.0), texture_index=[0], corner_uvs=np.full((1, 3, 2), 0.75),
                            textures=[np.full((2, 2, 3), 0.5)])
    assert np.allclose(surface.at(np.array([0]), np.array([0.2]), np.array([0.3])), 0.5)


def test_kept_gather_weights_give_the_same_bits_as_tracing_every_bounce(monkeypatch):
    """Bounces 2 and 3 apply the weights kept from bounce 1; with no room to keep them every bounce
    traces again: the same bits, and the rays counted say which happened."""
    import shprt_addon.core.bake.bounces as bounces
    kept, *_ = bake_scene(3)
    monkeypatch.setattr(bounces, "GATHER_CACHE_BYTES", 0)
    traced, *_ = bake_scene(3)
    assert np.array_equal(kept.total, traced.total)
    assert traced.rays > kept.rays


def test_a_first_pass_traced_in_ranges_elsewhere_gives_the_same_bits():
    """trace_gather_direct over three ranges of G (as a job's workers would), merged and handed to
    bake_with_bounces as front_direct: the same direct, totals and back twins as the whole bake, bit for bit;
    rows of the wrong shape are refused."""
    whole, (v, t, n, albedo, targets), settings = bake_scene(2)
    occluder = EmbreeOccluder(TriangleScene(v, t))
    cuts = [0, 7, v.shape[0] // 2, v.shape[0]]
    unit = GatherPoints(v, n, t).normals                         # what a job carries
    ranges = [trace_gather_direct(v[a:b], unit[a:b], occluder, settings, first_index=a) for a, b in zip(cuts, cuts[1:])]
    rows = np.concatenate([r for r, _ in ranges])
    back_hit = np.unique(np.concatenate([b for _, b in ranges]))
    assert back_hit.size > 0                                     # the walls' backs are hit
    again, *_ = bake_scene(2, front_direct=(rows, back_hit))
    assert np.array_equal(again.direct, whole.direct) and np.array_equal(again.total, whole.total)
    # The whole bake's first bounce reads its direct pass's hits; a pass traced elsewhere leaves
    # none here, so the first bounce traces G's rays again (the same hits, so the same bits).
    assert again.back_points == whole.back_points and again.rays == whole.rays + v.shape[0] * settings.rays
    with pytest.raises(ValueError, match="front_direct rows"):
        bake_scene(1, front_direct=(rows[1:], back_hit))


def test_ranges_traced_from_the_gathers_unit_normals_keep_their_bits():
    """A job carries G's normals as GatherPoints made them unit; its workers' first pass must use them as
    given: normalising a unit vector again moves some by an ulp, which turned a few points' frames and gave
    rows 1e-16 off the one-machine bake's (a job with bounces was not bit-identical). Normals of random
    lengths make sure some move; the merged ranges give the whole bake's bits; non-unit normals are refused."""
    v, t, n, albedo, targets = open_box_scene()
    # Turned off the axes (an axis-aligned unit normal normalises exactly), then given random lengths.
    axis, angle = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 0.77
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    turn = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k
    v, n = v @ turn.T, n @ turn.T
    scaled = n * np.random.default_rng(4).uniform(0.5, 2.0, (n.shape[0], 1))
    points = GatherPoints(v, scaled, t)
    again = points.normals / np.linalg.norm(points.normals, axis=1, keepdims=True)
    assert np.any(again != points.normals)                       # the case that lost the bits
    settings = TransferSettings(bands=3, rays=64)
    surface = SurfaceAlbedo(np.repeat(albedo[:, None, :], 3, axis=1))
    occluder = EmbreeOccluder(TriangleScene(v, t))
    whole = bake_with_bounces(points, targets, occluder, settings, BounceSettings(1), surface)
    cuts = [0, 11, v.shape[0]]
    ranges = [trace_gather_direct(v[a:b], points.normals[a:b], occluder, settings, first_index=a)
              for a, b in zip(cuts, cuts[1:])]
    front = (np.concatenate([r for r, _ in ranges]), np.unique(np.concatenate([b for _, b in ranges])))
    merged = bake_with_bounces(points, targets, occluder, settings, BounceSettings(1), surface, front_direct=front)
    assert np.array_equal(merged.direct, whole.direct) and np.array_equal(merged.total, whole.total)
    with pytest.raises(ValueError, match="unit length"):
        trace_gather_direct(v, scaled, occluder, settings)


def test_groups_are_a_stable_sort_of_the_keys():
    """The gather's one-sort grouping (_groups) orders the keys as a stable argsort does (equal keys
    in input order: the order of each group's sums, so the bounce's bits) and names each run's start
    and key, for repeated keys, keys too large to pack beside their positions, and a single key."""
    from shprt_addon.core.bake.bounces import _groups
    rng = np.random.default_rng(9)
    for keys in (rng.integers(0, 50, 4000), rng.integers(0, 2 ** 40, 300), rng.integers(2 ** 60, 2 ** 62, 50),
                 np.full(7, 3, dtype=np.int64), np.array([5], dtype=np.int64)):
        order, starts, distinct = _groups(keys)
        np.testing.assert_array_equal(order, np.argsort(keys, kind="stable"))
        expected, first = np.unique(keys[order], return_index=True)
        np.testing.assert_array_equal(distinct, expected)
        np.testing.assert_array_equal(starts, first)


@pytest.mark.parametrize("bounces", [1, 2])
def test_first_bounce_reads_the_direct_passes_hits_with_the_same_bits(monkeypatch, bounces):
    """The first bounce reads the hits the direct passes kept instead of tracing the same rays again:
    the same bits as tracing them (no room to keep any, or room for only some blocks before the
    budget runs out), and the rays counted are the direct passes' only: g + twins points x rays."""
    import shprt_addon.core.bake.bounces as module
    kept, (v, t, n, albedo, targets), settings = bake_scene(bounces, rays_per_block=2048)
    direct_rays = (v.shape[0] + kept.back_points) * settings.rays
    assert kept.rays == direct_rays
    for budget in (0, 20000):              # nothing kept; the first blocks kept, then the budget runs out
        monkeypatch.setattr(module, "HIT_CACHE_BYTES", budget)
        traced, *_ = bake_scene(bounces, rays_per_block=2048)
        np.testing.assert_array_equal(kept.total, traced.total)
        np.testing.assert_array_equal(kept.bounce_energy, traced.bounce_energy)
        assert traced.rays > kept.rays


#: The same bounce summed in two orders (per-triangle colour applied after the barycentric sums,
#: or per hit before them): float64 rounding of a few hundred terms.
SUM_ORDER_TOLERANCE = 1e-12


def test_textured_albedo_path_matches_the_constant_one_and_keeps_its_bits_in_any_blocks():
    """A texture of ones forces the gather's per-hit albedo path (textures, colours per corner):
    the same bounce as the constant-colour path up to summation order, and the same bits in any
    blocks and threads."""
    v, t, n, albedo, targets = open_box_scene()
    settings = TransferSettings(bands=3, rays=64)
    points, scene = GatherPoints(v, n, t), EmbreeOccluder(TriangleScene(v, t))
    corners = np.repeat(albedo[:, None, :], 3, axis=1)
    constant = SurfaceAlbedo(corners)
    textured = SurfaceAlbedo(corners, texture_index=np.zeros(t.shape[0], dtype=np.int64),
                             corner_uvs=np.full((t.shape[0], 3, 2), 0.5), textures=[np.ones((2, 2, 3))])
    assert constant.triangle_albedo is not None and textured.textures

    def bake(surface, **kwargs):
        return bake_with_bounces(points, targets, scene, settings, BounceSettings(2), surface, **kwargs).total

    plain, whole = bake(constant), bake(textured)
    assert np.abs(whole - plain).max() <= SUM_ORDER_TOLERANCE * np.abs(plain).max()
    assert np.array_equal(whole, bake(textured, rays_per_block=64 * 5, workers=2))


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_moves_block_by_block_within_every_pass(workers):
    """Each pass ('direct', 'back faces', 'bounce 1', ...) reports its points as its blocks finish,
    never backwards, and ends at done == total; the bits are those of a bake without progress."""
    calls = []
    result, (v, t, n, albedo, targets), _ = bake_scene(3, rays_per_block=64 * 7, workers=workers,
                                                        progress=lambda *call: calls.append(call))
    stages = list(dict.fromkeys(stage for stage, _, _ in calls))
    assert stages[0] == "direct" and stages[-3:] == ["bounce 1", "bounce 2", "bounce 3"]
    assert set(stages) - {"direct", "back faces", "bounce 1", "bounce 2", "bounce 3"} == set()
    for stage in stages:
        done = [d for s, d, _ in calls if s == stage]
        totals = [total for s, _, total in calls if s == stage]
        # Back faces come in rounds, each found by the last: their total grows, round by round.
        assert (len(set(totals)) == 1 or stage == "back faces") and totals == sorted(totals), (stage, totals)
        assert done == sorted(done) and all(d <= t for d, t in zip(done, totals)), (stage, done, totals)
        assert done[-1] == totals[-1], (stage, done, totals)
    g = v.shape[0]
    assert len([c for c in calls if c[0] == "direct"]) >= math.ceil(g / 7)     # one call per block of 7 points
    assert [c for c in calls if c[0] == "bounce 3"][-1][1:] == (targets, targets)  # the last: the baked points
    plain, *_ = bake_scene(3, rays_per_block=64 * 7, workers=workers)
    assert np.array_equal(result.total, plain.total)

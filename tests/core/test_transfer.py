"""The transfer bake's core: known answers, determinism, chunking, samplers, bad settings."""

import math
import threading

import numpy as np
import pytest

from shprt_addon.core.sh.convolution import clamped_cosine_coefficients
from shprt_addon.core.bake.transfer import (MAX_RAYS, QUEUED_BLOCKS_PER_WORKER, BakeCancelled, LocalToWorld, TransferSettings,
                                       bake_transfer)
from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.core.sh.rotation import sh_rotation_matrix
from shprt_addon.core.sampling.frames import frames_from_normals, random_azimuth_frames
from shprt_addon.core.sampling.hemisphere import SAMPLERS
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene, merge_triangle_sets
from shprt_addon.reference.brute_force_occluder import BruteForceOccluder
from bake_meshes import ROUNDING, Y00_PI, closed_box, embree, grid, parallel_square_form_factor, soup


@pytest.mark.parametrize("sampler", SAMPLERS)
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
def test_open_plane_is_exact_at_every_scale(sampler, scale):
    """Nothing occludes points on an open plane: T = A_l Y_lm(n), whatever the ray count."""
    v, t = grid(scale)
    points = np.random.default_rng(0).uniform(-0.9 * scale, 0.9 * scale, (40, 3))
    points[:, 2] = 0
    normals = np.tile([0.0, 0.0, 1.0], (40, 1))
    got = bake_transfer(points, normals, embree(v, t), TransferSettings(rays=37, sampler=sampler))
    np.testing.assert_allclose(got, clamped_cosine_coefficients(normals, 3), atol=ROUNDING)


@pytest.mark.parametrize("bands", [1, 2, 3, 4, 5])
def test_free_points_with_any_normal_are_exact(bands):
    """Points far above a plane, facing anywhere up: T = A_l Y_lm(n) for every band count."""
    v, t = grid(1.0)
    rng = np.random.default_rng(bands)
    normals = normalise_directions(rng.normal(size=(30, 3)) + [0, 0, 2.5])
    normals = normals[normals[:, 2] > 0.2]
    points = np.tile([0.0, 0.0, 1e6], (len(normals), 1))
    occluder = embree(np.vstack([v, [[0, 0, 1e6]]]), t)
    got = bake_transfer(points, normals, occluder, TransferSettings(bands=bands, rays=64))
    np.testing.assert_allclose(got, clamped_cosine_coefficients(normals, bands), atol=ROUNDING)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_inside_a_closed_box_transfer_is_zero(sampler):
    v, t = closed_box()
    points = np.random.default_rng(1).uniform(-0.5, 0.5, (20, 3))
    normals = normalise_directions(np.random.default_rng(2).normal(size=(20, 3)))
    got = bake_transfer(points, normals, embree(v, t), TransferSettings(rays=50, sampler=sampler))
    assert np.all(got == 0.0)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_ambient_occlusion_under_a_square_roof(sampler):
    """T_0 / (pi Y00) = 1 - F, F the form factor of a square roof seen from a point below its centre.

    Tolerance: the estimate of a visible fraction p from N rays has standard error
    <= sqrt(p (1 - p) / N) for independent rays; stratified and low-discrepancy sets
    do better, so 3 such standard errors (N = 1024) is a bound none should exceed.
    """
    rays = 1024
    v, t = grid(0.5, 1, z=0.3)
    floor_point = np.array([[0.0, 0.0, 0.0]])
    got = bake_transfer(floor_point, [[0, 0, 1.0]], embree(v, t), TransferSettings(rays=rays, sampler=sampler))
    expected = 1 - parallel_square_form_factor(0.5, 0.3)
    tolerance = 3 * math.sqrt(expected * (1 - expected) / rays)
    assert abs(got[0, 0] / Y00_PI - expected) < tolerance


def test_embree_agrees_with_brute_force():
    """Same rays, same triangles: the two back ends agree on (nearly) every ray.

    Rays that graze an edge can go either way in float32; allow 1 in 1000.
    """
    v, t = soup(60, 3)
    scene = TriangleScene(v, t)
    rng = np.random.default_rng(4)
    # Back ends take origins in their scene's frame: (x - centre) * to_unit.
    origins = ((rng.uniform(-1.5, 1.5, (4000, 3)) - scene.centre) * scene.to_unit).astype(np.float32)
    dirs = normalise_directions(rng.normal(size=(4000, 3))).astype(np.float32)
    a = EmbreeOccluder(scene).occluded(origins, dirs)
    b = BruteForceOccluder(scene).occluded(origins, dirs)
    assert 0.1 < a.mean() < 0.9                       # the soup really occludes some rays
    assert np.count_nonzero(a != b) <= 4


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_deterministic_and_chunked_bakes_are_bit_identical(sampler):
    """Same seed: same bits; chunks with first_index, other block sizes and threads: same bits."""
    v, t = soup(40, 5)
    occluder = embree(v, t)
    rng = np.random.default_rng(6)
    points = rng.uniform(-1, 1, (150, 3))
    normals = normalise_directions(rng.normal(size=(150, 3)))
    settings = TransferSettings(rays=96, sampler=sampler, seed=7)
    whole = bake_transfer(points, normals, occluder, settings, workers=1)
    again = bake_transfer(points, normals, occluder, settings, workers=2, rays_per_block=96 * 7)
    cut = [0, 1, 64, 65, 150]
    chunks = np.concatenate([bake_transfer(points[a:b], normals[a:b], occluder, settings, first_index=a,
                                           rays_per_block=96 * (3 + i), workers=1 + i % 2)
                             for i, (a, b) in enumerate(zip(cut[:-1], cut[1:]))])
    assert np.array_equal(whole, again)
    assert np.array_equal(whole, chunks)
    other_seed = bake_transfer(points, normals, occluder, TransferSettings(rays=96, sampler=sampler, seed=8))
    assert not np.array_equal(whole, other_seed)


@pytest.mark.parametrize("exponent", [-10, 13])
def test_power_of_two_scale_gives_identical_bits(exponent):
    """Scaling a scene by 2^k scales every float exactly, so the transfer is bit-identical."""
    v, t = soup(40, 9)
    rng = np.random.default_rng(10)
    points, normals = rng.uniform(-1, 1, (60, 3)), normalise_directions(rng.normal(size=(60, 3)))
    s = 2.0 ** exponent
    settings = TransferSettings(rays=64)
    assert np.array_equal(bake_transfer(points, normals, embree(v, t), settings),
                          bake_transfer(points * s, normals, embree(v * s, t), settings))


@pytest.mark.parametrize("scale", [1e-4, 1e-3, 1e4, 1e5])
def test_any_scale_gives_the_same_transfer(scale):
    """Non-power-of-two scales round differently, so a few grazing rays may flip: at most 2 of 128 per point."""
    v, t = soup(40, 11)
    rng = np.random.default_rng(12)
    points, normals = rng.uniform(-1, 1, (60, 3)), normalise_directions(rng.normal(size=(60, 3)))
    settings = TransferSettings(rays=128)
    ray_weight = math.pi / 128 * 0.6                  # one ray's largest effect on any coefficient (|Y| < 0.6 here)
    a = bake_transfer(points, normals, embree(v, t), settings)
    b = bake_transfer(points * scale, normals, embree(v * scale, t), settings)
    assert np.abs(a - b).max() <= 2 * ray_weight + ROUNDING


def test_offset_scene_far_from_origin():
    """Centring the occluder scene keeps float32 precision: a plane at 1e6 bakes like one at 0."""
    v, t = grid(1.0, 4)
    points = np.array([[0.1, 0.2, 0.0], [-0.3, 0.4, 0.0]])
    normals = np.array([[0, 0, 1.0], [0.6, 0, 0.8]])
    shift = np.array([1e6, -1e6, 1e6])
    s = TransferSettings(rays=64)
    np.testing.assert_allclose(bake_transfer(points + shift, normals, embree(v + shift, t), s),
                               bake_transfer(points, normals, embree(v, t), s), atol=ROUNDING)


def test_error_falls_with_rays():
    """Against a 16384-ray reference, every sampler's RMS error at 1024 rays is below a quarter of that at 16."""
    v, t = soup(50, 13)
    occluder = embree(v, t)
    rng = np.random.default_rng(14)
    points, normals = rng.uniform(-1, 1, (80, 3)), normalise_directions(rng.normal(size=(80, 3)))
    reference = bake_transfer(points, normals, occluder, TransferSettings(rays=16384, sampler="sobol", seed=99))
    for sampler in SAMPLERS:
        errors = [np.sqrt(np.mean((bake_transfer(points, normals, occluder,
                                                 TransferSettings(rays=n, sampler=sampler)) - reference) ** 2))
                  for n in (16, 1024)]
        assert errors[1] < errors[0] / 4, (sampler, errors)


def test_local_to_world_matches_sh_rotation():
    """The per-vertex fit rotation equals the general SH rotation matrix of each frame."""
    normals = normalise_directions(np.random.default_rng(15).normal(size=(5, 3)))
    frames = random_azimuth_frames(normals, 3, np.arange(5))
    local = np.random.default_rng(16).normal(size=(5, 25))
    world = LocalToWorld(5)(local, frames)
    for i in range(5):
        np.testing.assert_allclose(world[i], sh_rotation_matrix(frames[i], 5) @ local[i], atol=1e-12)


def test_frames_are_orthonormal_even_at_the_poles():
    normals = np.array([[0, 0, 1.0], [0, 0, -1.0], [1, 0, 0], [0, -1, 0], [1e-9, 0, -1]])
    f = frames_from_normals(normalise_directions(normals))
    for m in f:
        np.testing.assert_allclose(m.T @ m, np.eye(3), atol=1e-12)
        assert np.linalg.det(m) == pytest.approx(1.0)


def test_progress_and_cancel():
    v, t = grid()
    points = np.zeros((50, 3))
    normals = np.tile([0, 0, 1.0], (50, 1))
    seen = []
    bake_transfer(points, normals, embree(v, t), TransferSettings(rays=10), rays_per_block=100,
                  workers=1, progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (50, 50) and len(seen) == 5
    calls = []
    with pytest.raises(BakeCancelled):
        bake_transfer(points, normals, embree(v, t), TransferSettings(rays=10), rays_per_block=100,
                      workers=1, should_cancel=lambda: calls.append(1) or len(calls) > 2)


@pytest.mark.parametrize("kwargs, match", [
    ({"rays": 0}, "rays"), ({"rays": -5}, "rays"), ({"rays": MAX_RAYS + 1}, "rays"), ({"rays": 2.5}, "rays"),
    ({"bands": 0}, "bands"), ({"bands": 6}, "bands"), ({"sampler": "halton"}, "sampler"),
    ({"seed": -1}, "seed"), ({"offset_fraction": float("nan")}, "offset"),
])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TransferSettings(**kwargs)


def test_bad_points_and_normals_are_refused():
    v, t = grid()
    occ = embree(v, t)
    with pytest.raises(ValueError, match="NaN"):
        bake_transfer([[np.nan, 0, 0]], [[0, 0, 1]], occ, TransferSettings())
    with pytest.raises(ValueError, match="zero length"):
        bake_transfer([[0, 0, 0]], [[0, 0, 0]], occ, TransferSettings())
    with pytest.raises(ValueError, match="no triangles"):
        TriangleScene(np.zeros((3, 3)), np.zeros((0, 3), int))


def test_merge_offsets_indices():
    v, t = merge_triangle_sets([(np.zeros((3, 3)), [[0, 1, 2]]), (np.ones((3, 3)), [[0, 1, 2]])])
    assert t.tolist() == [[0, 1, 2], [3, 4, 5]] and v.shape == (6, 3)


class CountingOccluder:
    """An Embree occluder that counts the blocks traced (one ``occluded`` call per block)."""

    def __init__(self, occluder):
        self.inner, self.calls = occluder, 0
        self.centre, self.diagonal, self.to_unit = occluder.centre, occluder.diagonal, occluder.to_unit
        self._lock = threading.Lock()

    fail_from = None        # raise from this call on (1-based), as a failing back end would

    def occluded(self, origins, directions):
        with self._lock:
            self.calls += 1
            calls = self.calls
        if self.fail_from is not None and calls >= self.fail_from:
            raise RuntimeError("occluder failed")
        return self.inner.occluded(origins, directions)


#: Blocks a threaded bake may trace when its first block fails: that one and the
#: blocks queued behind it (QUEUED_BLOCKS_PER_WORKER per worker), never the rest.
def most_blocks_traced_after_an_error(workers):
    return 1 + QUEUED_BLOCKS_PER_WORKER * workers


@pytest.mark.parametrize("fail_in", ["progress", "occluder"])
def test_a_threaded_bake_stops_at_the_first_error(fail_in):
    """Two workers, 40 one-point blocks; the first progress call (or the occluder on its 3rd block) raises.
    The error surfaces and the remaining blocks are never traced (before: all 40 of 40 were)."""
    v, t = grid()
    points, normals = np.zeros((40, 3)), np.tile([0, 0, 1.0], (40, 1))
    occluder = CountingOccluder(embree(v, t))
    workers = 2

    def progress(done, total):
        raise RuntimeError("progress failed")

    if fail_in == "occluder":
        occluder.fail_from = 3
    with pytest.raises(RuntimeError, match="failed"):
        bake_transfer(points, normals, occluder, TransferSettings(rays=64), rays_per_block=64, workers=workers,
                      progress=progress if fail_in == "progress" else None)
    assert occluder.calls <= most_blocks_traced_after_an_error(workers), f"{occluder.calls} of 40 blocks traced"

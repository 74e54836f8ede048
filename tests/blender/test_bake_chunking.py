"""Chunked equals whole through the Blender path: threads, block sizes and splits change no bit.

Every random number of the core hashes (seed, global point index) and its sums
over rays are exact, so how points are grouped into blocks, threads or calls
cannot change a result (core/bake/transfer.py). Here that is checked on a real
two-object bake read from Blender, at float64 (what the core returns) and at the
stored float32 attributes.
"""

import functools

import numpy as np
import pytest

from shprt_addon.blender.bake import bake_job as bake_runner
from shprt_addon.core.bake.transfer import bake_transfer
from bake_scenes import bake, cube, grid, transfer_of, uv_sphere

pytestmark = pytest.mark.blender

#: 1024 rays per vertex puts 128 points in one default block: several blocks per object.
RAYS = 1024


def _scene(scene):
    ground = grid(scene, "A", segments=16, size=2.0)                        # 289 points, POINT
    box = cube(scene, "B", size=0.6, location=(0.2, 0.1, 0.5))             # 24 points, CORNER
    ball = uv_sphere(scene, "C", segments=12, rings=6, radius=0.3, location=(-0.5, -0.4, 0.35))
    return [ground, box, ball]


def _bake_capturing(objects, monkeypatch, sampler, transfer=bake_transfer, **kwargs):
    """Bake the objects together; returns (float64 per-point results per object, float32 attributes)."""
    captured = []

    def capture(*args, **kw):
        out = transfer(*args, **kw)
        captured.append(out.copy())
        return out

    monkeypatch.setattr(bake_runner, "bake_transfer", capture)
    bake(objects, rays=RAYS, seed=11, sampler=sampler, **kwargs)
    monkeypatch.undo()
    return captured, [transfer_of(o.data).copy() for o in objects]


def _assert_identical(a, b):
    (points_a, stored_a), (points_b, stored_b) = a, b
    assert len(points_a) == len(points_b) == 3
    for x, y in zip(points_a, points_b):
        assert x.dtype == np.float64 and np.array_equal(x, y)
    for x, y in zip(stored_a, stored_b):
        assert np.array_equal(x, y)


SAMPLERS = ["fibonacci", "stratified", "sobol"]


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_one_thread_and_two_threads_agree_bit_for_bit(scene, monkeypatch, sampler):
    """A bake of A, B, C together with workers=1 and with workers=2 (blocks finishing in any order) gives
    bit-identical float64 transfers and stored attributes, and the scene really shadows itself."""
    objects = _scene(scene)
    one = _bake_capturing(objects, monkeypatch, sampler, workers=1)
    two = _bake_capturing(objects, monkeypatch, sampler, workers=2)
    _assert_identical(one, two)
    assert one[0][0][:, 0].min() < 0.5 * one[0][0][:, 0].max(), "A must be shadowed by B and C"


@pytest.mark.parametrize("rays_per_block", [RAYS, 37 * RAYS, 1 << 20])
@pytest.mark.parametrize("sampler", SAMPLERS)
def test_block_size_changes_nothing(scene, monkeypatch, sampler, rays_per_block):
    """The same bake with 1 point per block, 37 per block, or every object in one block is bit-identical to
    the default blocking."""
    objects = _scene(scene)
    default = _bake_capturing(objects, monkeypatch, sampler, workers=2)
    blocked = _bake_capturing(objects, monkeypatch, sampler, workers=2,
                              transfer=functools.partial(bake_transfer, rays_per_block=rays_per_block))
    _assert_identical(default, blocked)


def _split_in_two(points, normals, occluder, settings, first_index=0, spacing=None, inward=None, face_normals=None,
                  **kwargs):
    """bake_transfer done as two calls, [0, k) and [k, n) with first_index moved on (and each point's spacing,
    inward vector and face normal going with it): how a farm would chunk."""
    k = max(1, points.shape[0] // 3)
    head = bake_transfer(points[:k], normals[:k], occluder, settings, first_index=first_index,
                         spacing=spacing[:k], inward=inward[:k], face_normals=face_normals[:k], **kwargs)
    tail = bake_transfer(points[k:], normals[k:], occluder, settings, first_index=first_index + k,
                         spacing=spacing[k:], inward=inward[k:], face_normals=face_normals[k:], **kwargs)
    return np.concatenate([head, tail])


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_split_calls_with_first_index_change_nothing(scene, monkeypatch, sampler):
    """Each object's points baked as two separate core calls, the second with first_index = k, give the same
    bits as one call."""
    objects = _scene(scene)
    whole = _bake_capturing(objects, monkeypatch, sampler, workers=1)
    split = _bake_capturing(objects, monkeypatch, sampler, workers=1, transfer=_split_in_two)
    _assert_identical(whole, split)


def test_a_different_seed_does_change_the_bits(scene, monkeypatch):
    """The identity checks above can fail: the same bake with another seed (other random azimuths) differs."""
    objects = _scene(scene)
    first = _bake_capturing(objects, monkeypatch, "fibonacci", workers=1)
    monkeypatch.setattr(bake_runner, "bake_transfer", bake_transfer)
    bake(objects, rays=RAYS, seed=12, workers=1)
    assert not np.array_equal(first[1][0], transfer_of(objects[0].data))

"""Rays, scenes and checks shared by the packet loop's tests (test_packet_occlusion.py, test_packet_intersect.py).

QUERIES names both queries of EmbreeOccluder (``occluded``, ``intersect``) with how two answers
are held equal bit for bit, so that the checks both must pass are written once.
"""

import threading

import numpy as np
import pytest

from bake_meshes import closed_box, soup
from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.raytrace import packet_occlusion
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.occluder import RayHits
from shprt_addon.raytrace.triangle_scene import TriangleScene

#: Not a multiple of the packet width, so the last packet has unused lanes.
RAYS = 20_003
#: The bake's origins: a view of (m, 4) float32 rows (16-byte stride).
PADDED = 4


def needs_packets():
    if packet_occlusion.packet_loop() is None:
        pytest.skip(f"the packet loop is not built or cannot load here ({packet_occlusion.LIBRARY_PATH}; make native)")


def box_scene():
    return TriangleScene(*closed_box(1.0))


def soup_scene():
    return TriangleScene(*soup(300, 5))


def strided_rays(triangle_scene, count, seed, spread):
    """(origins (count, 3) float32 view of (count, 4) rows, directions (count, 3) float32) in the scene's frame."""
    rng = np.random.default_rng(seed)
    padded = np.zeros((count, PADDED), dtype=np.float32)
    world = rng.uniform(-spread, spread, (count, 3))
    padded[:, :3] = (world - triangle_scene.centre) * triangle_scene.to_unit
    return padded[:, :3], normalise_directions(rng.normal(size=(count, 3)), np.float32)


def both_loops(triangle_scene, traversal):
    packets = EmbreeOccluder(triangle_scene, traversal=traversal)
    embreex = EmbreeOccluder(triangle_scene, traversal=traversal, packets=False)
    assert (packets.loop, embreex.loop) == ("packets", "embreex")
    return packets, embreex


def in_two_threads(query, origins, directions, repeats=3):
    """[(half, [query's answers for that half of the rays, ``repeats`` times])] from two threads
    started together (a barrier), each querying its own half: the loop must release the GIL and
    share nothing between calls."""
    half = origins.shape[0] // 2
    halves = [slice(0, half), slice(half, None)]
    results, start = [None, None], threading.Barrier(2)

    def trace(k):
        start.wait()
        results[k] = [query(origins[halves[k]], directions[halves[k]]) for _ in range(repeats)]

    threads = [threading.Thread(target=trace, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return list(zip(halves, results))


def degenerate_rays(triangle_scene):
    """(origins, directions) of 4001 rays through ``triangle_scene``, some with NaN or infinite origins,
    NaN or zero directions: rays a broken mesh could make, where both loops must answer alike."""
    origins, directions = strided_rays(triangle_scene, 4001, 7, spread=2.0)
    origins, directions = origins.copy(), directions.copy()
    origins[::7, 0], origins[::13, 2] = np.nan, np.inf
    directions[::11, 1], directions[::17] = np.nan, 0.0
    return origins, directions


def bits(array):
    """The float32 array's bit patterns, so that -0.0 and 0.0 (and NaNs) count as different."""
    return np.ascontiguousarray(array, dtype=np.float32).view(np.uint32)


def assert_same_hits(a, b):
    """Two RayHits agree bit for bit."""
    np.testing.assert_array_equal(a.triangle, b.triangle)
    assert a.triangle.dtype == b.triangle.dtype == np.int32
    np.testing.assert_array_equal(bits(a.u), bits(b.u))
    np.testing.assert_array_equal(bits(a.v), bits(b.v))
    np.testing.assert_array_equal(a.back, b.back)
    assert a.u.dtype == a.v.dtype == np.float32 and a.back.dtype == bool


def assert_same_blocked(a, b):
    """Two occlusion answers agree ray by ray (bool arrays)."""
    assert a.dtype == b.dtype == bool
    np.testing.assert_array_equal(a, b)


def answer_count(answer):
    """How many rays an answer of either query covers."""
    return answer.shape[0] if isinstance(answer, np.ndarray) else answer.triangle.shape[0]


def answer_part(answer, rows):
    """The answer of either query for the rays ``rows`` (a slice) only."""
    if isinstance(answer, np.ndarray):
        return answer[rows]
    return RayHits(answer.triangle[rows], answer.u[rows], answer.v[rows], answer.back[rows])


#: query name -> the check that two of its answers are the same bit for bit.
QUERIES = {"occluded": assert_same_blocked, "intersect": assert_same_hits}

"""The intersect query (raytrace/occluder.py Intersector): Embree against the brute-force reference.

The same random triangle soup as test_occluder.py; per ray the first triangle hit, its
barycentrics and the side it was hit from must agree, and agree with the occlusion query.
"""

import numpy as np
import pytest

from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.occluder import Intersector
from shprt_addon.raytrace.triangle_scene import TriangleScene
from shprt_addon.reference.brute_force_occluder import BruteForceOccluder

from test_occluder import GRAZING_SHARE, soup

RAYS = 3000
#: Embree intersects in float32; barycentrics of the same hit agree to a few float32
#: ulps of the unit-sized frame (relative error of a solved 3x3 system, ~1e-6 each).
BARYCENTRIC_TOLERANCE = 1e-4


def _rays(seed, count=RAYS):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-1.5, 1.5, (count, 3))
    return points, normalise_directions(rng.normal(size=(count, 3))).astype(np.float32)


@pytest.mark.parametrize("back_end", [EmbreeOccluder, BruteForceOccluder], ids=lambda b: b.__name__)
def test_back_ends_are_intersectors(back_end):
    assert isinstance(back_end(TriangleScene(*soup(5, 1))), Intersector)


@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e-3, 0.0), (1.0, 1e4)])
def test_embree_intersect_agrees_with_brute_force(scale, offset):
    v, t = soup(60, 3)
    points, directions = _rays(4)
    scene = TriangleScene(v * scale + offset, t)
    origins = ((points * scale + offset - scene.centre) * scene.to_unit).astype(np.float32)
    embree, brute = EmbreeOccluder(scene), BruteForceOccluder(scene)
    a, b = embree.intersect(origins, directions), brute.intersect(origins, directions)
    same = a.triangle == b.triangle
    assert np.count_nonzero(~same) <= GRAZING_SHARE * RAYS
    assert 0.1 < np.mean(a.triangle >= 0) < 0.9
    both = same & (a.triangle >= 0)
    assert np.max(np.abs(a.u[both] - b.u[both])) < BARYCENTRIC_TOLERANCE
    assert np.max(np.abs(a.v[both] - b.v[both])) < BARYCENTRIC_TOLERANCE
    assert np.array_equal(a.back[both], b.back[both])
    assert 0.2 < a.back[both].mean() < 0.8                 # random soup: both sides are hit
    # Misses say so everywhere; a hit is exactly an occluded ray.
    miss = a.triangle < 0
    assert not a.back[miss].any() and not a.u[miss].any() and not a.v[miss].any()
    assert np.array_equal(a.triangle >= 0, embree.occluded(origins, directions))


def test_known_hit_on_one_triangle():
    """A ray straight down onto triangle (0,0,0), (1,0,0), (0,1,0) at (0.2, 0.5): u = 0.2, v = 0.5,
    the front (winding normal +Z); from below it is the back."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    scene = TriangleScene(v, np.array([[0, 1, 2]]))
    for back_end in (EmbreeOccluder, BruteForceOccluder):
        tracer = back_end(scene)
        o = ((np.array([[0.2, 0.5, 1.0], [0.2, 0.5, -1.0], [2.0, 2.0, 1.0]]) - scene.centre)
             * scene.to_unit).astype(np.float32)
        d = np.array([[0, 0, -1], [0, 0, 1], [0, 0, -1]], np.float32)
        hits = tracer.intersect(o, d)
        assert hits.triangle.tolist() == [0, 0, -1]
        assert np.allclose(hits.u[:2], 0.2, atol=1e-6) and np.allclose(hits.v[:2], 0.5, atol=1e-6)
        assert hits.back.tolist() == [False, True, False]

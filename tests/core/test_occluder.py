"""The occlusion back ends share one interface (raytrace/occluder.py) and agree ray by ray.

The Embree back end is checked against the numpy brute-force reference on one random
triangle soup, moved and scaled (Mitsuba 3's ray-offset tests parametrise over scale and
offset the same way): the shared frame (x - centre) * to_unit must make the answers
independent of where the scene is and how large.
"""

import numpy as np
import pytest

from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.occluder import Occluder, SceneOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from shprt_addon.reference.brute_force_occluder import BruteForceOccluder

BACK_ENDS = [EmbreeOccluder, BruteForceOccluder]
RAYS = 3000
#: Rays that graze an edge or a vertex can go either way between Embree's float32
#: watertight test and the float64 Möller-Trumbore; 1 in 1000 of random rays at most.
GRAZING_SHARE = 1e-3


def soup(n_triangles, seed):
    """(vertices (3n, 3), triangles (n, 3)) of n random triangles in [-1.4, 1.4]^3."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1, 1, (n_triangles, 1, 3))
    v = (centres + 0.4 * rng.normal(size=(n_triangles, 3, 3))).reshape(-1, 3)
    return v, np.arange(3 * n_triangles).reshape(-1, 3)


@pytest.mark.parametrize("back_end", BACK_ENDS, ids=lambda b: b.__name__)
def test_back_ends_satisfy_the_protocol(back_end):
    """Each back end is an Occluder (runtime_checkable) with the frame of its TriangleScene."""
    scene = TriangleScene(*soup(5, 1))
    occluder = back_end(scene)
    assert isinstance(occluder, Occluder)
    assert isinstance(occluder, SceneOccluder)
    assert isinstance(occluder.name, str) and occluder.name
    assert occluder.centre.shape == (3,) and occluder.centre.dtype == np.float64
    assert occluder.diagonal == scene.diagonal
    mantissa, _ = np.frexp(occluder.to_unit)
    assert mantissa == 0.5                              # a power of two
    assert 0.5 <= occluder.diagonal * occluder.to_unit < 1.0


def test_something_without_occluded_is_not_an_occluder():
    """The Protocol can fail: the shared set-up alone is not a back end."""
    assert not isinstance(SceneOccluder(TriangleScene(*soup(5, 1))), Occluder)


@pytest.mark.parametrize("scale, offset", [(1.0, 0.0), (1e-4, 0.0), (3e4, 0.0), (1.0, 1e5), (0.01, -300.0)])
def test_embree_agrees_with_brute_force_at_any_place_and_size(scale, offset):
    """Same world rays through the same triangles: both back ends answer the same, and the
    answers are those of the unmoved unit scene (the frame makes the trace scale-free)."""
    v, t = soup(60, 3)
    rng = np.random.default_rng(4)
    points = rng.uniform(-1.5, 1.5, (RAYS, 3))
    directions = normalise_directions(rng.normal(size=(RAYS, 3))).astype(np.float32)
    answers = []
    for vertices, world_points in ((v, points), (v * scale + offset, points * scale + offset)):
        scene = TriangleScene(vertices, t)
        origins = ((world_points - scene.centre) * scene.to_unit).astype(np.float32)
        answers += [back_end(scene).occluded(origins, directions) for back_end in BACK_ENDS]
    unit_embree, unit_brute, embree, brute = answers
    assert 0.1 < unit_embree.mean() < 0.9                        # the soup really occludes some rays
    assert np.count_nonzero(embree != brute) <= GRAZING_SHARE * RAYS
    assert np.count_nonzero(embree != unit_embree) <= GRAZING_SHARE * RAYS


def test_timed_occluder_answers_as_the_wrapped_back_end_and_counts_its_time():
    """TimedOccluder (the bake's split of tracing from projecting) keeps the wrapped back end's frame,
    name and answers ray for ray, and adds up a positive time over the threads that called it."""
    from concurrent.futures import ThreadPoolExecutor
    from shprt_addon.raytrace.timed_occluder import TimedOccluder
    v, t = soup(40, seed=3)
    inner = EmbreeOccluder(TriangleScene(v, t))
    timed = TimedOccluder(inner)
    assert isinstance(timed, Occluder) and timed.name == inner.name
    assert timed.to_unit == inner.to_unit and timed.diagonal == inner.diagonal
    np.testing.assert_array_equal(timed.centre, inner.centre)
    rng = np.random.default_rng(4)
    origins = rng.uniform(-0.5, 0.5, (RAYS, 3)).astype(np.float32)
    directions = normalise_directions(rng.normal(size=(RAYS, 3)), np.float32)
    blocks = [(origins[a:a + 500], directions[a:a + 500]) for a in range(0, RAYS, 500)]
    with ThreadPoolExecutor(2) as pool:
        answers = list(pool.map(lambda block: timed.occluded(*block), blocks))
    np.testing.assert_array_equal(np.concatenate(answers), inner.occluded(origins, directions))
    assert timed.seconds > 0.0 and 1 <= len(timed.threads) <= 2

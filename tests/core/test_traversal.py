"""The Embree back end's traversal setting (raytrace/traversal.py) reaches Embree and does what it says.

Known answers: rays from inside a closed icosphere aimed at its edges and vertices must all be
blocked by a watertight test; Moeller-Trumbore without Embree's robust flag lets a measured 5-8%
through. On an open scene of random rays (a plane under a sphere) the two agree bit for bit
(measured: 0 differing rays of 9.19 M on the equal-error benchmark's rays). Both copies of the
triangles into Embree (buffer and element, raytrace/embree_buffers.py) honour the setting.
"""

import numpy as np
import pytest

from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder, embree_available
from shprt_addon.raytrace.traversal import DEFAULT_TRAVERSAL, TRAVERSAL_NAMES, TRAVERSALS, check_traversal
from shprt_addon.raytrace.triangle_scene import TriangleScene
from embree_flags import is_robust

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex is not installed")

#: Points per edge the edge-aimed rays go through (random along it), besides every vertex.
POINTS_PER_EDGE = 16

#: Watertight misses of edge-aimed rays: measured 5 of these 248,322 (2 of Blender's own
#: icosphere of the same size): Embree's robust test is watertight in its own float32
#: arithmetic, a handful of rays still slip between its bounds tests and the triangle
#: test; 1e-4 (24 rays) leaves room for that and is far below a leak through the edges.
WATERTIGHT_MISS_FRACTION = 1e-4

#: Fast (no robust flag) misses of the same rays: measured 13,759 of 248,322 (5.5%; 8.2% on
#: Blender's icosphere); at 1% the test fails by a wide margin if the flag never reaches Embree.
FAST_MISS_FRACTION = 0.01

#: Random rays that may differ between the two on an open scene: a random ray meets a shared
#: edge within float32's rounding about 4 times in 10^7 (2 of 5,000,000 inside a closed
#: sphere; 0 of 9.19 M on the benchmark), so 1e-5 allows that with room and still catches a
#: traversal that answers differently away from edges.
DIFFERING_RAY_FRACTION = 1e-5

RANDOM_RAYS = 200_000


def icosphere(subdivisions):
    """(vertices (v, 3) float64 on the unit sphere, triangles (t, 3) int64), outward winding:
    the icosahedron with each triangle split in four ``subdivisions`` times, shared midpoints."""
    g = (1 + 5 ** 0.5) / 2
    vertices = [(-1, g, 0), (1, g, 0), (-1, -g, 0), (1, -g, 0), (0, -1, g), (0, 1, g), (0, -1, -g), (0, 1, -g),
                (g, 0, -1), (g, 0, 1), (-g, 0, -1), (-g, 0, 1)]
    vertices = [np.array(v, dtype=np.float64) / np.linalg.norm(v) for v in vertices]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
             (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(subdivisions):
        midpoints, split = {}, []

        def middle(a, b):
            key = (min(a, b), max(a, b))
            if key not in midpoints:
                m = vertices[a] + vertices[b]
                vertices.append(m / np.linalg.norm(m))
                midpoints[key] = len(vertices) - 1
            return midpoints[key]

        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            split += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = split
    return np.array(vertices), np.array(faces, dtype=np.int64)


def edge_aimed_rays(occluder, seed):
    """(origins, directions) (m, 3) float32 in the occluder's frame: from random points near the
    sphere's centre towards random points on every triangle's edges, and towards every vertex."""
    rng = np.random.default_rng(seed)
    v, t = occluder.vertices.astype(np.float64), occluder.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    s = rng.random((len(edges), POINTS_PER_EDGE, 1))
    targets = np.concatenate([(v[edges[:, 0], None] * (1 - s) + v[edges[:, 1], None] * s).reshape(-1, 3), v])
    radius = np.abs(v).max()
    origins = rng.uniform(-0.3 * radius, 0.3 * radius, targets.shape)
    return origins.astype(np.float32), normalise_directions(targets - origins, np.float32)


def test_the_list_is_watertight_then_fast_and_names_are_checked():
    assert TRAVERSAL_NAMES == ("watertight", "fast") and DEFAULT_TRAVERSAL == "watertight"
    assert all(label and description for _, label, description in TRAVERSALS)
    assert check_traversal("fast") == "fast"
    with pytest.raises(ValueError, match=r"--traversal must be one of watertight, fast, got 'bogus'"):
        check_traversal("bogus", "--traversal")


def test_an_unknown_traversal_is_refused_by_the_occluder():
    scene = TriangleScene(*icosphere(0))
    with pytest.raises(ValueError, match=r"traversal must be one of watertight, fast, got 'robust'"):
        EmbreeOccluder(scene, traversal="robust")


@pytest.mark.parametrize("element_copy", [False, True])
def test_the_setting_reaches_embree_as_its_robust_flag(element_copy):
    """Both copies of the triangles: watertight (and the default) set RTC_SCENE_FLAG_ROBUST, fast does not."""
    scene = TriangleScene(*icosphere(1))
    default = EmbreeOccluder(scene, element_copy=element_copy)
    fast = EmbreeOccluder(scene, element_copy=element_copy, traversal="fast")
    assert (default.traversal, fast.traversal) == ("watertight", "fast")
    assert default.copy == fast.copy == ("element" if element_copy else "buffer")
    assert is_robust(default) and not is_robust(fast)


@pytest.mark.parametrize("element_copy", [False, True])
def test_edge_aimed_rays_leak_out_of_a_closed_sphere_only_when_fast(element_copy):
    """Inside a closed icosphere (5,120 triangles) every ray must be blocked; aimed at the edges,
    the watertight test blocks all but a tiny fraction and the fast one lets many through."""
    scene = TriangleScene(*icosphere(4))
    watertight = EmbreeOccluder(scene, element_copy=element_copy)
    fast = EmbreeOccluder(scene, element_copy=element_copy, traversal="fast")
    origins, directions = edge_aimed_rays(watertight, seed=1)
    assert origins.shape[0] == 3 * 5120 * POINTS_PER_EDGE + 2562
    watertight_misses = np.count_nonzero(~watertight.occluded(origins, directions))
    fast_misses = np.count_nonzero(~fast.occluded(origins, directions))
    assert watertight_misses <= WATERTIGHT_MISS_FRACTION * origins.shape[0], watertight_misses
    assert fast_misses >= FAST_MISS_FRACTION * origins.shape[0], fast_misses


def test_random_rays_on_an_open_scene_agree_between_the_two():
    """A plane under a sphere, random rays from around it: occluded and the first hit's triangle the same,
    but for a named tiny fraction; the scene really blocks a good share of them."""
    sphere_v, sphere_t = icosphere(3)
    sphere_v = sphere_v * 0.5 + [0.2, 0.0, 0.7]
    plane_v = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], dtype=np.float64)
    vertices = np.concatenate([sphere_v, plane_v])
    triangles = np.concatenate([sphere_t, np.array([[0, 1, 2], [0, 2, 3]]) + len(sphere_v)])
    scene = TriangleScene(vertices, triangles)
    watertight, fast = EmbreeOccluder(scene), EmbreeOccluder(scene, traversal="fast")
    rng = np.random.default_rng(7)
    world = rng.uniform([-1.5, -1.5, 0.01], [1.5, 1.5, 1.5], (RANDOM_RAYS, 3))
    outside = np.linalg.norm(world - [0.2, 0.0, 0.7], axis=1) > 0.55        # not inside the ball
    origins = ((world[outside] - scene.centre) * scene.to_unit).astype(np.float32)
    directions = normalise_directions(rng.normal(size=origins.shape), np.float32)
    a, b = watertight.occluded(origins, directions), fast.occluded(origins, directions)
    assert 0.3 < a.mean() < 0.9
    allowed = DIFFERING_RAY_FRACTION * origins.shape[0]
    assert np.count_nonzero(a != b) <= allowed
    hit_a, hit_b = watertight.intersect(origins, directions), fast.intersect(origins, directions)
    assert np.count_nonzero(hit_a.triangle != hit_b.triangle) <= allowed

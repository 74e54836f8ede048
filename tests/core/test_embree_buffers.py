"""Embree's buffers filled by one copy (raytrace/embree_buffers.py) answer as embreex's own copy.

The fast path hands Embree the same float32 vertices and uint32 indices as embreex's
element-by-element TriangleMesh, so every query must answer the same bit for bit: the
bake's bits depend on it. Known answers too: a unit square hit or missed where it must
be, so that a geometry attached to the wrong place, or not at all, fails.
"""

import numpy as np
import pytest

from shprt_addon.core.sh.basis import normalise_directions
from shprt_addon.raytrace import embree_buffers
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder, embree_available
from shprt_addon.raytrace.triangle_scene import TriangleScene

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex is not installed")

RAYS = 20000


def noisy_grid(n, seed):
    """(vertices (n*n, 3), triangles (2 (n-1)^2, 3)) of a bumpy grid: shared vertices, many hits."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    vertices = np.column_stack([x.ravel(), y.ravel(), 0.1 * rng.normal(size=n * n)])
    i = np.arange(n * n).reshape(n, n)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return vertices, np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])


def random_rays(count, seed):
    rng = np.random.default_rng(seed)
    origins = (rng.uniform(-1, 1, (count, 3)) * [0.25, 0.25, 0.05]).astype(np.float32)   # around the grid
    return origins, normalise_directions(rng.normal(size=(count, 3)), np.float32)


def test_buffer_copy_is_used_with_the_bundled_embreex():
    """The layout checks pass for the embreex this project ships, so bakes take the fast path."""
    occluder = EmbreeOccluder(TriangleScene(*noisy_grid(4, 1)))
    assert occluder.copy == "buffer"
    assert EmbreeOccluder(TriangleScene(*noisy_grid(4, 1)), element_copy=True).copy == "element"


def test_buffer_copy_answers_as_the_element_copy_bit_for_bit():
    """occluded and intersect (triangle, u, v, back face) of 20k random rays: identical arrays."""
    scene = TriangleScene(*noisy_grid(60, 2))
    fast, slow = EmbreeOccluder(scene), EmbreeOccluder(scene, element_copy=True)
    assert (fast.copy, slow.copy) == ("buffer", "element")
    origins, directions = random_rays(RAYS, 3)
    blocked = fast.occluded(origins, directions)
    assert 0.2 < blocked.mean() < 0.8                      # the grid really blocks some rays
    np.testing.assert_array_equal(blocked, slow.occluded(origins, directions))
    a, b = fast.intersect(origins, directions), slow.intersect(origins, directions)
    for name in ("triangle", "u", "v", "back"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_buffer_copy_gives_the_known_hits_of_a_square():
    """Two triangles of the square [-1, 1]^2 at z = 0: rays straight down hit inside it and miss
    outside, with the triangle and barycentrics a square's split gives."""
    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    scene = TriangleScene(vertices, triangles)
    occluder = EmbreeOccluder(scene)
    assert occluder.copy == "buffer"
    world = np.array([[0.5, -0.5, 1.0], [-0.5, 0.5, 1.0], [1.5, 0.0, 1.0], [0.0, 0.0, -1.0]])
    origins = ((world - scene.centre) * scene.to_unit).astype(np.float32)
    down = np.tile(np.float32([0, 0, -1]), (4, 1))
    np.testing.assert_array_equal(occluder.occluded(origins, down), [True, True, False, False])
    hits = occluder.intersect(origins, down)
    np.testing.assert_array_equal(hits.triangle, [0, 1, -1, -1])
    # (0.5, -0.5) in triangle (v0, v1, v2) = v0 + u (v1 - v0) + v (v2 - v0): u = 0.5, v = 0.25.
    np.testing.assert_allclose([hits.u[0], hits.v[0]], [0.5, 0.25], atol=1e-6)
    assert not hits.back[0]                    # the winding normal is +z, the ray comes from above


def test_an_unconfirmed_layout_falls_back_to_the_element_copy(monkeypatch):
    """Where the objects' sizes are not embreex's known layout, nothing is read through a pointer:
    the occluder copies element by element and still answers as before."""
    scene = TriangleScene(*noisy_grid(20, 4))
    reference = EmbreeOccluder(scene, element_copy=True)
    monkeypatch.setattr(embree_buffers, "_SCENE_SIZE", embree_buffers._SCENE_SIZE + 8)
    fallback = EmbreeOccluder(scene)
    assert fallback.copy == "element"
    origins, directions = random_rays(2000, 5)
    np.testing.assert_array_equal(fallback.occluded(origins, directions), reference.occluded(origins, directions))


def test_pointers_are_refused_for_a_scene_of_another_device():
    """The scene's device field must be the device given: a scene made with its own device is refused."""
    from embreex import rtcore, rtcore_scene
    device = rtcore.EmbreeDevice()
    assert embree_buffers.embreex_pointers(rtcore_scene.EmbreeScene(device), device) is not None
    assert embree_buffers.embreex_pointers(rtcore_scene.EmbreeScene(), device) is None

"""The compiled packet loop's first-hit query (rtcIntersect8) answers as embreex's rtcIntersect1 loop, bit for bit.

A bake with diffuse bounces traces every ray through ``EmbreeOccluder.intersect``, and its bits
depend on the triangle, the barycentrics u, v and the side of every hit. Eight rays per
rtcIntersect8 call must give exactly embreex's answers ray by ray: the triangle ids, the bits of
u, v and of Embree's geometric normal Ng (whose sign against the direction is the back-face flag),
on random rays through a closed box (from inside every ray hits a back face: a known answer) and
an open triangle soup, for both traversals; strided origins as the bake passes them; counts
around the packet width; one direction for all rays; degenerate rays; two threads at once; and
the fallback to embreex's loop where the library is missing or was built before shprt_intersect8.
"""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from shprt_addon.raytrace import embree_occluder, packet_occlusion
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder, embree_available
from shprt_addon.raytrace.traversal import TRAVERSAL_NAMES

from test_packet_occlusion import (RAYS, PADDED, box_scene, both_loops, degenerate_rays, in_two_threads, needs_packets,
                                   soup_scene, strided_rays)

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex is not installed")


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


def embreex_raw(occluder, origins, directions):
    """embreex's own output dict of rtcIntersect1, ray by ray."""
    return occluder._scene.run(np.ascontiguousarray(origins, dtype=np.float32),
                               np.ascontiguousarray(directions, dtype=np.float32), query='INTERSECT', output=True)


def test_the_known_hits_from_inside_a_closed_box_are_back_faces():
    """closed_box winds its faces outwards: from inside, every ray hits, and hits a back face."""
    needs_packets()
    scene = box_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = strided_rays(scene, RAYS, 1, spread=0.9)
    hits = packets.intersect(origins, directions)
    assert (hits.triangle >= 0).all() and hits.back.all()
    assert ((hits.u >= 0) & (hits.v >= 0) & (hits.u + hits.v <= 1)).all()
    assert_same_hits(hits, embreex.intersect(origins, directions))


@pytest.mark.parametrize("traversal", TRAVERSAL_NAMES)
@pytest.mark.parametrize("scene_of", [box_scene, soup_scene], ids=["closed box", "open soup"])
def test_random_rays_hit_as_embreex_bit_for_bit(scene_of, traversal):
    """Rays from inside and outside the box and through the soup: hits and misses, fronts and backs."""
    needs_packets()
    scene = scene_of()
    packets, embreex = both_loops(scene, traversal)
    origins, directions = strided_rays(scene, RAYS, 2, spread=2.0)
    assert origins.strides[0] == 4 * PADDED
    hits = packets.intersect(origins, directions)
    assert_same_hits(hits, embreex.intersect(origins, directions))
    hit = hits.triangle >= 0
    assert 0.1 < hit.mean() < 0.9, hit.mean()                  # the test can tell a wrong answer
    assert 0.2 < hits.back[hit].mean() < 0.8, hits.back[hit].mean()
    assert (hits.u[~hit] == 0).all() and (hits.v[~hit] == 0).all() and not hits.back[~hit].any()
    # The raw answers behind them: Embree's primID, u, v and Ng of every hit.
    primitive, u, v, normal = packets._packets.intersect(packets._scene_pointer, origins, directions)
    raw = embreex_raw(embreex, origins, directions)
    np.testing.assert_array_equal(primitive, raw['primID'])
    for mine, theirs in ((u, raw['u']), (v, raw['v']), (normal, raw['Ng'])):
        np.testing.assert_array_equal(bits(mine[hit]), bits(theirs[hit]))
    assert (normal[~hit] == 0).all()
    # Contiguous arrays too (the benchmark's recorded rays).
    assert_same_hits(packets.intersect(np.ascontiguousarray(origins), directions), hits)


@pytest.mark.parametrize("count", [0, 1, 7, 8, 9, 17])
def test_counts_around_the_packet_width(count):
    needs_packets()
    scene = soup_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = strided_rays(scene, count, 3, spread=2.0)
    hits = packets.intersect(origins, directions)
    assert hits.triangle.shape == hits.u.shape == hits.v.shape == hits.back.shape == (count,)
    assert hits.u.dtype == hits.v.dtype == np.float32 and hits.back.dtype == bool
    assert_same_hits(hits, embreex.intersect(origins, directions))


def test_one_direction_for_every_ray_as_embreex_allows():
    """Rays straight down onto the square [-1, 1]^2: hits inside it, misses outside and from below."""
    needs_packets()
    from shprt_addon.raytrace.triangle_scene import TriangleScene
    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
    scene = TriangleScene(vertices, np.array([[0, 1, 2], [0, 2, 3]]))
    packets, embreex = both_loops(scene, "watertight")
    world = np.array([[0.5, -0.5, 1.0], [-0.5, 0.5, 1.0], [1.5, 0.0, 1.0], [0.0, 0.0, -1.0]] * 3)   # 12 rays
    origins = ((world - scene.centre) * scene.to_unit).astype(np.float32)
    down = np.float32([[0, 0, -1]])
    hits = packets.intersect(origins, down)
    np.testing.assert_array_equal(hits.triangle, [0, 1, -1, -1] * 3)
    assert not hits.back.any()                                  # the square's winding faces up
    assert_same_hits(hits, embreex.intersect(origins, np.tile(down, (len(world), 1))))


def test_degenerate_rays_hit_as_embreex():
    """NaN and infinite origins, NaN and zero directions: whatever Embree says, both loops say the same."""
    needs_packets()
    scene = soup_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = degenerate_rays(scene)
    assert_same_hits(packets.intersect(origins, directions), embreex.intersect(origins, directions))


def test_two_threads_intersecting_at_once_give_the_same_answers():
    needs_packets()
    scene = soup_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = strided_rays(scene, 4 * RAYS, 4, spread=2.0)
    expected = embreex.intersect(origins, directions)
    for half, answers in in_two_threads(packets.intersect, origins, directions):
        for answer in answers:
            np.testing.assert_array_equal(answer.triangle, expected.triangle[half])
            np.testing.assert_array_equal(bits(answer.u), bits(expected.u[half]))
            np.testing.assert_array_equal(bits(answer.v), bits(expected.v[half]))
            np.testing.assert_array_equal(answer.back, expected.back[half])


def test_without_the_library_intersect_uses_embreexs_loop(monkeypatch):
    scene = soup_scene()
    origins, directions = strided_rays(scene, RAYS, 6, spread=2.0)
    expected = EmbreeOccluder(scene, packets=False).intersect(origins, directions)
    monkeypatch.setattr(embree_occluder, "packet_loop", lambda: None)
    missing = EmbreeOccluder(scene)
    assert missing.loop == "embreex"
    assert_same_hits(missing.intersect(origins, directions), expected)


def test_a_library_built_before_shprt_intersect8_is_not_used(tmp_path):
    """A stale build with the shadow-ray function only: no packet loop at all (embreex's loop for both queries)."""
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None:
        pytest.skip(f"no C compiler ({compiler})")
    if not sys.platform.startswith("linux"):
        pytest.skip("the packet loop loads on Linux only")
    source, library = tmp_path / "old.c", tmp_path / "libold.so"
    source.write_text("void shprt_occluded8(void) {}\n")
    subprocess.run([compiler, "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    assert packet_occlusion._load(str(library)) is None
    # The current library, for contrast, loads.
    if packet_occlusion.packet_loop() is not None:
        assert packet_occlusion._load(packet_occlusion.LIBRARY_PATH) is not None


def test_rays_of_the_wrong_shape_are_refused():
    needs_packets()
    occluder = EmbreeOccluder(soup_scene())
    with pytest.raises(ValueError, match=r"rays must be \(m, 3\)"):
        occluder.intersect(np.zeros((4, 2), np.float32), np.zeros((4, 3), np.float32))
    with pytest.raises(ValueError, match="4 origins but 3 directions"):
        occluder.intersect(np.zeros((4, 3), np.float32), np.zeros((3, 3), np.float32))

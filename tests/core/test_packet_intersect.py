"""The compiled packet loop's first-hit query (rtcIntersect8) answers as embreex's rtcIntersect1 loop, bit for bit.

A bake with diffuse bounces traces every ray through ``EmbreeOccluder.intersect``, and its bits
depend on the triangle, the barycentrics u, v and the side of every hit. Eight rays per
rtcIntersect8 call must give exactly embreex's answers ray by ray: the triangle ids, the bits of
u, v and of Embree's geometric normal Ng (whose sign against the direction is the back-face flag),
on random rays through a closed box (from inside every ray hits a back face: a known answer) and
an open triangle soup, for both traversals; strided origins as the bake passes them; one
direction for all rays; and no packet loop from a library built before shprt_intersect8. The
checks both queries share (counts around the packet width, degenerate rays, two threads, rays of
the wrong shape, the fallback to embreex's loop) run for this query too, in
test_packet_occlusion.py over packet_rays.QUERIES.
"""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from shprt_addon.raytrace import packet_occlusion
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder, embree_available
from shprt_addon.raytrace.traversal import TRAVERSAL_NAMES

from packet_rays import PADDED, RAYS, assert_same_hits, bits, both_loops, box_scene, needs_packets, soup_scene, strided_rays

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex is not installed")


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

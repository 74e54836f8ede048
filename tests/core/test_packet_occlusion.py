"""The compiled packet loop (raytrace/packet_occlusion.py) answers as embreex's own loop, bit for bit.

Eight rays per rtcOccluded8 call must give exactly the answers of rtcOccluded1 ray by ray: the
bake's bits depend on it. Random rays through a closed box (from inside: every ray is blocked, a
known answer) and an open triangle soup, for both traversals; strided origins as the bake passes
them; and the Makefile's ``native`` target, with a compiler and without one. The checks both
queries must pass (``occluded`` here and ``intersect``, whose own checks are in
test_packet_intersect.py) run over packet_rays.QUERIES: counts that are not a multiple of eight,
and none or one; degenerate rays; two threads at once; rays of the wrong shape; and the
fallback to embreex's loop where the library is missing or the scene's pointers unconfirmed.
"""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO
from packet_rays import (PADDED, QUERIES, RAYS, answer_count, answer_part, both_loops, box_scene, degenerate_rays,
                         in_two_threads, needs_packets, soup_scene, strided_rays)
from shprt_addon.raytrace import embree_occluder, packet_occlusion
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder, embree_available
from shprt_addon.raytrace.traversal import TRAVERSAL_NAMES
from shprt_addon.raytrace.triangle_scene import TriangleScene

pytestmark = pytest.mark.skipif(not embree_available(), reason="embreex is not installed")

def test_the_packet_loop_is_used_where_built_and_refused_on_request():
    needs_packets()
    assert EmbreeOccluder(box_scene()).loop == "packets"
    assert EmbreeOccluder(box_scene(), packets=False).loop == "embreex"


@pytest.mark.parametrize("traversal", TRAVERSAL_NAMES)
def test_every_ray_from_inside_a_closed_box_is_blocked_in_both_loops(traversal):
    needs_packets()
    scene = box_scene()
    packets, embreex = both_loops(scene, traversal)
    origins, directions = strided_rays(scene, RAYS, 1, spread=0.9)
    assert origins.strides[0] == 4 * PADDED
    blocked = packets.occluded(origins, directions)
    assert blocked.dtype == bool and blocked.shape == (RAYS,)
    np.testing.assert_array_equal(blocked, embreex.occluded(origins, directions))
    assert blocked.all()


@pytest.mark.parametrize("traversal", TRAVERSAL_NAMES)
@pytest.mark.parametrize("scene_of", [box_scene, soup_scene], ids=["closed box", "open soup"])
def test_random_rays_answer_as_embreex_bit_for_bit(scene_of, traversal):
    """Rays from inside and outside the box, and through the soup: some blocked, some not."""
    needs_packets()
    scene = scene_of()
    packets, embreex = both_loops(scene, traversal)
    origins, directions = strided_rays(scene, RAYS, 2, spread=2.0)
    blocked = packets.occluded(origins, directions)
    np.testing.assert_array_equal(blocked, embreex.occluded(origins, directions))
    assert 0.1 < blocked.mean() < 0.9, blocked.mean()       # the test can tell a wrong answer
    # Contiguous arrays too (the benchmark's recorded rays).
    contiguous = np.ascontiguousarray(origins)
    np.testing.assert_array_equal(packets.occluded(contiguous, directions), blocked)


@pytest.mark.parametrize("query", QUERIES)
@pytest.mark.parametrize("count", [0, 1, 7, 8, 9, 17])
def test_counts_around_the_packet_width(count, query):
    needs_packets()
    scene = soup_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = strided_rays(scene, count, 3, spread=2.0)
    answer = getattr(packets, query)(origins, directions)
    assert answer_count(answer) == count
    QUERIES[query](answer, getattr(embreex, query)(origins, directions))


def test_the_known_hits_of_a_square():
    """Rays straight down onto the square [-1, 1]^2 hit inside it and miss outside and from below."""
    needs_packets()
    vertices = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
    scene = TriangleScene(vertices, np.array([[0, 1, 2], [0, 2, 3]]))
    occluder = EmbreeOccluder(scene)
    assert occluder.loop == "packets"
    world = np.array([[0.5, -0.5, 1.0], [-0.5, 0.5, 1.0], [1.5, 0.0, 1.0], [0.0, 0.0, -1.0]] * 3)   # 12 rays
    origins = ((world - scene.centre) * scene.to_unit).astype(np.float32)
    down = np.tile(np.float32([0, 0, -1]), (len(world), 1))
    np.testing.assert_array_equal(occluder.occluded(origins, down), [True, True, False, False] * 3)
    # One direction for every ray, as embreex's run allows.
    np.testing.assert_array_equal(occluder.occluded(origins, down[:1]), [True, True, False, False] * 3)


@pytest.mark.parametrize("query", QUERIES)
def test_two_threads_tracing_at_once_give_the_same_answers(query):
    needs_packets()
    scene = soup_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = strided_rays(scene, 4 * RAYS, 4, spread=2.0)
    expected = getattr(embreex, query)(origins, directions)
    for half, answers in in_two_threads(getattr(packets, query), origins, directions):
        for answer in answers:
            QUERIES[query](answer, answer_part(expected, half))


@pytest.mark.parametrize("query", QUERIES)
def test_without_the_library_the_occluder_uses_embreexs_loop(monkeypatch, tmp_path, query):
    """A missing library file, another platform, or an unconfirmed scene layout: embreex's loop, same answers."""
    assert packet_occlusion._load(str(tmp_path / "absent.so")) is None
    monkeypatch.setattr(packet_occlusion.sys, "platform", "win32")
    assert packet_occlusion._load(packet_occlusion.LIBRARY_PATH) is None
    monkeypatch.undo()
    scene = soup_scene()
    origins, directions = strided_rays(scene, RAYS, 6, spread=2.0)
    expected = getattr(EmbreeOccluder(scene, packets=False), query)(origins, directions)
    monkeypatch.setattr(embree_occluder, "packet_loop", lambda: None)
    missing = EmbreeOccluder(scene)
    assert missing.loop == "embreex"
    QUERIES[query](getattr(missing, query)(origins, directions), expected)
    monkeypatch.undo()
    monkeypatch.setattr(packet_occlusion.embree_buffers, "embreex_pointers", lambda scene, device: None)
    unconfirmed = EmbreeOccluder(scene)
    assert unconfirmed.loop == "embreex"
    QUERIES[query](getattr(unconfirmed, query)(origins, directions), expected)


@pytest.mark.parametrize("query", QUERIES)
def test_degenerate_rays_answer_as_embreex(query):
    """NaN and infinite origins, NaN and zero directions: whatever Embree says, both loops say the same."""
    needs_packets()
    scene = soup_scene()
    packets, embreex = both_loops(scene, "watertight")
    origins, directions = degenerate_rays(scene)
    QUERIES[query](getattr(packets, query)(origins, directions), getattr(embreex, query)(origins, directions))


def _make():
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    return shutil.which("make")


def test_make_native_without_a_compiler_says_so_in_one_line_and_succeeds():
    result = subprocess.run([_make(), "-s", "native", "CC=shprt-no-such-compiler"], cwd=REPO,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert len(result.stdout.splitlines()) == 1 and "embreex's ray loop" in result.stdout, result.stdout


def test_make_native_builds_a_library_that_loads_and_traces(tmp_path):
    """The Makefile's rule, into a temporary file: the library it builds answers as embreex."""
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None:
        pytest.skip(f"no C compiler ({compiler})")
    if not sys.platform.startswith("linux"):
        pytest.skip("the packet loop loads on Linux only")
    target = tmp_path / "libshprt_occlusion.so"
    result = subprocess.run([_make(), "-s", "native", f"NATIVE_LIBRARY={target}"], cwd=REPO,
                            capture_output=True, text=True)
    assert result.returncode == 0 and target.is_file(), result.stdout + result.stderr
    loop = packet_occlusion._load(str(target))
    assert loop is not None
    scene = soup_scene()
    embreex = EmbreeOccluder(scene, packets=False)
    origins, directions = strided_rays(scene, 999, 8, spread=2.0)
    pointer = packet_occlusion.scene_pointer(embreex._scene, embreex._device)
    np.testing.assert_array_equal(loop.occluded(pointer, origins, directions), embreex.occluded(origins, directions))
    # Its first-hit query too (tests/core/test_packet_intersect.py has the rest).
    np.testing.assert_array_equal(loop.intersect(pointer, origins, directions)[0],
                                  embreex.intersect(origins, directions).triangle)


@pytest.mark.parametrize("query", QUERIES)
def test_rays_of_the_wrong_shape_are_refused(query):
    needs_packets()
    trace = getattr(EmbreeOccluder(soup_scene()), query)
    with pytest.raises(ValueError, match=r"rays must be \(m, 3\)"):
        trace(np.zeros((4, 2), np.float32), np.zeros((4, 3), np.float32))
    with pytest.raises(ValueError, match="4 origins but 3 directions"):
        trace(np.zeros((4, 3), np.float32), np.zeros((3, 3), np.float32))

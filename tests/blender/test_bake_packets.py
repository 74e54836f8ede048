"""A whole bake through the compiled packet loop (raytrace/packet_occlusion.py) writes the very bits
of a bake through embreex's own loop, for both traversals. (A bake with diffuse bounces traces every
ray as a first-hit query, ``intersect``, which stays on embreex's loop: nothing to compare there.)"""

import pytest

from bake_scenes import bake, cube, grid, snapshot, uv_sphere

from shprt_addon.raytrace import embree_occluder, packet_occlusion
from shprt_addon.raytrace.traversal import TRAVERSAL_NAMES

pytestmark = pytest.mark.blender

RAYS = 64


def _scene_objects(scene):
    return [grid(scene, "ground", segments=8), cube(scene, "box", size=0.6, location=(0.4, 0, 0.5)),
            uv_sphere(scene, "ball", radius=0.4, location=(-0.5, 0.2, 0.45))]


def _attributes(objects):
    return {o.name: snapshot(o.data)["attributes"] for o in objects}


@pytest.mark.parametrize("traversal", TRAVERSAL_NAMES)
def test_the_bake_is_bit_identical_with_and_without_the_packet_loop(scene, monkeypatch, traversal):
    if packet_occlusion.packet_loop() is None:
        pytest.skip(f"the packet loop is not built or cannot load here ({packet_occlusion.LIBRARY_PATH}; make native)")
    objects = _scene_objects(scene)
    calls = []
    traced = packet_occlusion.PacketLoop.occluded
    monkeypatch.setattr(packet_occlusion.PacketLoop, "occluded",
                        lambda self, *args: calls.append(1) or traced(self, *args))
    bake(objects, rays=RAYS, traversal=traversal)
    assert calls, "the bake did not trace through the packet loop"
    with_packets = _attributes(objects)
    monkeypatch.setattr(embree_occluder, "packet_loop", lambda: None)
    calls.clear()
    bake(objects, rays=RAYS, traversal=traversal)
    assert not calls
    without = _attributes(objects)
    assert set(with_packets) == {"ground", "box", "ball"}
    for name in with_packets:
        assert with_packets[name].keys() == without[name].keys()
        for attribute, value in with_packets[name].items():
            assert value == without[name][attribute], f"{name}.{attribute} differs between the two loops"

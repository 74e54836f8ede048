"""A whole bake through the compiled packet loop (raytrace/packet_occlusion.py) writes the very bits
of a bake through embreex's own loop, for both traversals: the shadowed bake (rtcOccluded8 against
rtcOccluded1) and a bake with diffuse bounces, which traces every ray as a first-hit query
(rtcIntersect8 against rtcIntersect1) and writes SHPRT_TR*/TG*/TB*."""

import pytest

from bake_scenes import bake, cube, grid, snapshot, uv_sphere
from bounce_scenes import coloured_box

from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.raytrace import embree_occluder, packet_occlusion
from shprt_addon.raytrace.traversal import TRAVERSAL_NAMES

pytestmark = pytest.mark.blender

RAYS = 64
#: Two bounces: the gather of the first bounce's irradiance goes through a second first-hit pass.
BOUNCES = 2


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


@pytest.mark.parametrize("traversal", TRAVERSAL_NAMES)
def test_a_bounce_bake_is_bit_identical_with_and_without_the_packet_loop(scene, monkeypatch, traversal):
    if packet_occlusion.packet_loop() is None:
        pytest.skip(f"the packet loop is not built or cannot load here ({packet_occlusion.LIBRARY_PATH}; make native)")
    ball, floor, walls = coloured_box(scene, segments=4)
    objects = [ball, floor, *walls]
    calls = []
    traced = packet_occlusion.PacketLoop.intersect
    monkeypatch.setattr(packet_occlusion.PacketLoop, "intersect",
                        lambda self, *args: calls.append(1) or traced(self, *args))
    result = bake(objects, rays=RAYS, traversal=traversal, bounces=BounceSettings(BOUNCES))
    assert result.bounces_done == BOUNCES
    assert calls, "the bounce bake did not trace through the packet loop's intersect"
    with_packets = _attributes(objects)
    monkeypatch.setattr(embree_occluder, "packet_loop", lambda: None)
    calls.clear()
    bake(objects, rays=RAYS, traversal=traversal, bounces=BounceSettings(BOUNCES))
    assert not calls
    without = _attributes(objects)
    for name, attributes in with_packets.items():
        assert {f"SHPRT_{c}{j}" for c in ("TR", "TG", "TB") for j in range(3)} <= attributes.keys(), name
        assert attributes.keys() == without[name].keys()
        for attribute, value in attributes.items():
            assert value == without[name][attribute], f"{name}.{attribute} differs between the two loops"

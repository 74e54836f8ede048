"""Embree occlusion through embreex: the fast back end."""

import numpy as np

from .embree_buffers import attach_triangles
from .packet_occlusion import packet_loop, scene_pointer
from .occluder import RayHits, SceneOccluder
from .traversal import DEFAULT_TRAVERSAL, check_traversal, is_watertight

try:
    from embreex import rtcore, rtcore_scene
    from embreex.mesh_construction import TriangleMesh
except ImportError:     # a plain Blender without the bundled wheel
    rtcore_scene = None


def embree_available():
    return rtcore_scene is not None


class EmbreeOccluder(SceneOccluder):
    """One Embree scene of a TriangleScene (all objects together: they shadow each other).

    ``occluded`` is thread-safe and releases the GIL inside Embree.

    copy : how the triangles went into Embree: 'buffer' (one copy per buffer,
    raytrace/embree_buffers.py) or 'element' (embreex's TriangleMesh, element by element;
    also what ``element_copy=True`` asks for, the slow obvious twin the tests compare with).

    traversal : a name of traversal.TRAVERSALS: 'watertight' (default) sets Embree's
    RTC_SCENE_FLAG_ROBUST, as embreex does by default; 'fast' leaves it off (raytrace/traversal.py).

    loop : how ``occluded`` and ``intersect`` trace: 'packets' (eight rays per rtcOccluded8 or
    rtcIntersect8 call through the compiled loop of raytrace/packet_occlusion.py, where it was
    built and the scene's pointers are confirmed) or 'embreex' (embreex's own loop of
    rtcOccluded1 and rtcIntersect1). Both answer the same bit for bit. ``packets=False`` asks
    for embreex's loop (tests and benchmarks compare the two).
    """

    name = "embree"

    def __init__(self, triangle_scene, element_copy=False, traversal=DEFAULT_TRAVERSAL, packets=True):
        if rtcore_scene is None:
            raise ImportError("embreex is not installed")
        self.traversal = check_traversal(traversal)     # before any Embree object is made
        super().__init__(triangle_scene)
        self._device = rtcore.EmbreeDevice()
        self._scene = rtcore_scene.EmbreeScene(self._device, robust=is_watertight(traversal))
        if not element_copy and attach_triangles(self._scene, self._device, self.vertices, self.triangles):
            self.copy = "buffer"
        else:
            TriangleMesh(self._scene, self.vertices, self.triangles)
            self.copy = "element"
        # embreex builds the BVH (rtcCommitScene) lazily in the first query: build it here,
        # once, where the bake times building, and not in whichever worker thread comes
        # first (two threads' first queries would each commit the scene).
        self._scene.run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32), query='OCCLUDED')
        self._packets = packet_loop() if packets else None
        self._scene_pointer = scene_pointer(self._scene, self._device) if self._packets else None
        if self._scene_pointer is None:
            self._packets = None
        self.loop = "packets" if self._packets else "embreex"

    def occluded(self, origins, directions):
        """(m,) bool: True where the ray from ``origins`` along ``directions`` hits a triangle.

        origins, directions : (m, 3) float32 in the frame (x - centre) * to_unit (occluder.Occluder).
        """
        # Both loops read float32 (m, 3) arrays through their strides, so a strided
        # view (the bake's padded origins) goes in without a copy.
        if self._packets is not None:
            return self._packets.occluded(self._scene_pointer, origins, directions)
        hits = self._scene.run(np.asarray(origins, dtype=np.float32),
                               np.asarray(directions, dtype=np.float32), query='OCCLUDED')
        return hits != -1

    def intersect(self, origins, directions):
        """RayHits (occluder.RayHits) of the first hit of each ray; the arguments as for ``occluded``.

        Embree's geometric normal Ng is the winding normal (b - a) x (c - a) (up to
        length), so a back-face hit is direction . Ng > 0.
        """
        d = np.asarray(directions, dtype=np.float32)
        if self._packets is not None:
            # The packet loop writes 0 for u, v and Ng of a miss itself.
            triangle, u, v, normal = self._packets.intersect(self._scene_pointer, origins, d)
            hit = triangle >= 0
        else:
            out = self._scene.run(np.asarray(origins, dtype=np.float32), d, query='INTERSECT', output=True)
            triangle, normal = out['primID'], out['Ng']
            hit = triangle >= 0
            # Embree leaves u, v and Ng of a miss undefined in principle: zero them.
            u = np.where(hit, out['u'], np.float32(0))
            v = np.where(hit, out['v'], np.float32(0))
        back = hit & (np.einsum("ij,ij->i", d, normal) > 0)
        return RayHits(triangle.astype(np.int32, copy=False), u, v, back)

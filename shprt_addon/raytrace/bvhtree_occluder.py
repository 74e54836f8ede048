"""Blender's BVHTree as an occlusion back end: slow, for a Blender without embreex.

One Python call per ray (about 1-3 microseconds each, against Embree's ~0.2 in
native code): a bake works, but tens of times slower. The bake says so loudly.
"""

import numpy as np

from .occluder import SceneOccluder


class BVHTreeOccluder(SceneOccluder):
    """One BVHTree of a TriangleScene; :class:`occluder.Occluder`'s interface."""

    name = "bvhtree"

    def __init__(self, triangle_scene):
        from mathutils.bvhtree import BVHTree
        super().__init__(triangle_scene)
        self._tree = BVHTree.FromPolygons(self.vertices.tolist(), self.triangles.tolist(), all_triangles=True)

    def occluded(self, origins, directions):
        """(m,) bool for (m, 3) float32 origins and directions in the frame (see occluder.Occluder)."""
        cast = self._tree.ray_cast
        out = np.empty(len(origins), dtype=bool)
        for i, (o, d) in enumerate(zip(origins.tolist(), directions.tolist())):
            out[i] = cast(o, d)[0] is not None
        return out

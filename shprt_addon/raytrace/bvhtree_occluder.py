"""Blender's BVHTree as an occlusion back end: slow, for a Blender without embreex.

One Python call per ray (about 1-3 microseconds each, against Embree's ~0.2 in
native code): a bake works, but tens of times slower. The bake says so loudly.
"""

import numpy as np


class BVHTreeOccluder:
    name = "bvhtree"

    def __init__(self, triangle_scene):
        from mathutils.bvhtree import BVHTree
        self.centre = triangle_scene.centre
        self.diagonal = triangle_scene.diagonal
        self.to_unit = triangle_scene.to_unit
        self._tree = BVHTree.FromPolygons(triangle_scene.vertices.tolist(),
                                          triangle_scene.triangles.tolist(), all_triangles=True)

    def occluded(self, origins, directions):
        cast = self._tree.ray_cast
        out = np.empty(len(origins), dtype=bool)
        for i, (o, d) in enumerate(zip(origins.tolist(), directions.tolist())):
            out[i] = cast(o, d)[0] is not None
        return out

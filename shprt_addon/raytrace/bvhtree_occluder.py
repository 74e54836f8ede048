"""Blender's BVHTree as an occlusion back end: slow, for a Blender without embreex.

One Python call per ray (about 1-3 microseconds each, against Embree's ~0.2 in
native code): a bake works, but tens of times slower. The bake says so loudly.
"""

import numpy as np

from .occluder import RayHits, SceneOccluder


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

    def intersect(self, origins, directions):
        """RayHits (occluder.RayHits) of the first hit of each ray (one Python call per ray)."""
        cast = self._tree.ray_cast
        m = len(origins)
        triangle = np.full(m, -1, dtype=np.int32)
        points = np.zeros((m, 3))
        for i, (o, d) in enumerate(zip(origins.tolist(), directions.tolist())):
            location, _normal, index, _distance = cast(o, d)
            if location is not None:
                triangle[i], points[i] = index, location
        hit = triangle >= 0
        # Barycentrics of the hit point in its triangle, solved in float64.
        t = self.triangles[np.where(hit, triangle, 0)]
        a, b, c = (self.vertices[t[:, j]].astype(np.float64) for j in range(3))
        e1, e2, w = b - a, c - a, points - a
        d11, d12, d22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
        w1, w2 = (w * e1).sum(1), (w * e2).sum(1)
        den = np.where(hit, d11 * d22 - d12 * d12, 1.0)
        u = np.where(hit, (d22 * w1 - d12 * w2) / den, 0.0).astype(np.float32)
        v = np.where(hit, (d11 * w2 - d12 * w1) / den, 0.0).astype(np.float32)
        normal = np.cross(e1, e2)
        back = hit & ((np.asarray(directions, dtype=np.float64) * normal).sum(1) > 0)
        return RayHits(triangle, u, v, back)

"""Brute-force ray-triangle occlusion in numpy: the slow, obvious reference. No bpy use."""

import numpy as np

from ..raytrace.occluder import RayHits, SceneOccluder

#: Möller-Trumbore's parallel test: |det| below this (relative to the edge
#: lengths' product) is a ray in the triangle's plane, which never occludes.
PARALLEL_EPSILON = 1e-12


class BruteForceOccluder(SceneOccluder):
    """Tests every ray against every triangle (Möller and Trumbore 1997). Small meshes only."""

    name = "brute-force"

    def __init__(self, triangle_scene):
        super().__init__(triangle_scene)
        v = self.vertices.astype(np.float64)
        t = self.triangles
        self.v0 = v[t[:, 0]]
        self.e1 = v[t[:, 1]] - self.v0
        self.e2 = v[t[:, 2]] - self.v0

    def _hits(self, o, d):
        """Per ray-triangle pair: hit mask, u, v, t, det, each (r, t) for (r, 1, 3) o and d."""
        scale = np.linalg.norm(self.e1, axis=1) * np.linalg.norm(self.e2, axis=1)
        p = np.cross(d, self.e2[None])
        det = np.einsum("rtk,tk->rt", p, self.e1)
        ok = np.abs(det) > PARALLEL_EPSILON * scale[None]
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - self.v0[None]
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, self.e1[None])
        v = np.einsum("rtk,rtk->rt", np.broadcast_to(d, q.shape), q) * inv
        t = np.einsum("rtk,tk->rt", q, self.e2) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        return hit, u, v, t, det

    def intersect(self, origins, directions, rays_at_once=256):
        """RayHits (raytrace.occluder.RayHits) of the nearest hit of each ray, in float64.

        Möller-Trumbore's det = (d x e2) . e1 = -d . (e1 x e2): a back-face hit (d . n > 0
        for the winding normal n = e1 x e2) is det < 0.
        """
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        m = o.shape[0]
        triangle = np.full(m, -1, dtype=np.int32)
        u_out = np.zeros(m, dtype=np.float32)
        v_out = np.zeros(m, dtype=np.float32)
        back = np.zeros(m, dtype=bool)
        for a in range(0, m, rays_at_once):
            hit, u, v, t, det = self._hits(o[a:a + rays_at_once, None, :], d[a:a + rays_at_once, None, :])
            distance = np.where(hit, t, np.inf)
            nearest = np.argmin(distance, axis=1)
            rows = np.arange(nearest.shape[0])
            any_hit = hit[rows, nearest]
            block = slice(a, a + nearest.shape[0])
            triangle[block] = np.where(any_hit, nearest, -1)
            u_out[block] = np.where(any_hit, u[rows, nearest], 0.0)
            v_out[block] = np.where(any_hit, v[rows, nearest], 0.0)
            back[block] = any_hit & (det[rows, nearest] < 0)
        return RayHits(triangle, u_out, v_out, back)

    def occluded(self, origins, directions, rays_at_once=256):
        """(m,) bool for (m, 3) origins and directions in the frame (see raytrace.occluder.Occluder),
        ``rays_at_once`` rays against all triangles per numpy step."""
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        out = np.zeros(o.shape[0], dtype=bool)
        for a in range(0, o.shape[0], rays_at_once):
            hit = self._hits(o[a:a + rays_at_once, None, :], d[a:a + rays_at_once, None, :])[0]
            out[a:a + rays_at_once] = hit.any(axis=1)
        return out

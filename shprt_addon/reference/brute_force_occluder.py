"""Brute-force ray-triangle occlusion in numpy: the slow, obvious reference. No bpy use."""

import numpy as np

from ..raytrace.occluder import SceneOccluder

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

    def occluded(self, origins, directions, rays_at_once=256):
        """(m,) bool for (m, 3) origins and directions in the frame (see raytrace.occluder.Occluder),
        ``rays_at_once`` rays against all triangles per numpy step."""
        o = np.asarray(origins, dtype=np.float64)
        d = np.asarray(directions, dtype=np.float64)
        out = np.zeros(o.shape[0], dtype=bool)
        scale = np.linalg.norm(self.e1, axis=1) * np.linalg.norm(self.e2, axis=1)
        for a in range(0, o.shape[0], rays_at_once):
            oo, dd = o[a:a + rays_at_once, None, :], d[a:a + rays_at_once, None, :]
            p = np.cross(dd, self.e2[None])
            det = np.einsum("rtk,tk->rt", p, self.e1)
            ok = np.abs(det) > PARALLEL_EPSILON * scale[None]
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            s = oo - self.v0[None]
            u = np.einsum("rtk,rtk->rt", s, p) * inv
            q = np.cross(s, self.e1[None])
            v = np.einsum("rtk,rtk->rt", np.broadcast_to(dd, q.shape), q) * inv
            t = np.einsum("rtk,tk->rt", q, self.e2) * inv
            hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
            out[a:a + rays_at_once] = hit.any(axis=1)
        return out

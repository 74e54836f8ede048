"""The geometry every occlusion back end is built from. No bpy use."""

import math

import numpy as np


class TriangleScene:
    """World-space triangles of all the objects that cast shadows, centred.

    Attributes
    ----------
    centre : (3,) float64, the bounding box's centre (back ends store vertices
        relative to it, so float32 keeps its precision far from the origin).
    diagonal : float, the bounding box's diagonal (the scale for ray offsets).
    to_unit : float, a power of two that brings the diagonal into [0.5, 1): back ends
        work in (x - centre) * to_unit. Embree intersects in float32 with terms cubic in
        the coordinates, which overflow beyond about 5e12 and flush to zero below
        1e-13; a power of two scales every float exactly, so bakes stay bit-identical.
    vertices : (v, 3) float32, (x - centre) * to_unit.
    triangles : (t, 3) int32 vertex indices.
    """

    def __init__(self, vertices, triangles):
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if t.shape[0] == 0:
            raise ValueError("no triangles to trace against")
        if not np.all(np.isfinite(v)):
            raise ValueError("triangle vertices contain NaN or Inf")
        if t.min() < 0 or t.max() >= v.shape[0]:
            raise ValueError("triangle indices out of range")
        referenced = np.zeros(v.shape[0], dtype=bool)     # a mask, not np.unique: no sort
        referenced[t.ravel()] = True
        used = v[referenced]
        low, high = used.min(axis=0), used.max(axis=0)
        self.centre = 0.5 * (low + high)
        self.diagonal = float(np.linalg.norm(high - low))
        self.to_unit = 2.0 ** -math.frexp(self.diagonal)[1] if self.diagonal > 0 else 1.0
        self.vertices = ((v - self.centre) * self.to_unit).astype(np.float32)
        self.triangles = t.astype(np.int32)


def merge_triangle_sets(parts):
    """One (vertices, triangles) pair from a list of (vertices (v, 3), triangles (t, 3)) pairs."""
    vertices, triangles, offset = [], [], 0
    for v, t in parts:
        vertices.append(np.asarray(v, dtype=np.float64).reshape(-1, 3))
        triangles.append(np.asarray(t, dtype=np.int64).reshape(-1, 3) + offset)
        offset += vertices[-1].shape[0]
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(vertices), np.concatenate(triangles)

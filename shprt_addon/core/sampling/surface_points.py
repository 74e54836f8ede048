"""Area-uniform points on a mesh's triangles, stratified, from counter-based random numbers. No bpy use.

Used by the surface error (core/bake/surface_error.py: where to compare the
interpolated vertex transfer with a reference) and by the least-squares fit
(core/bake/least_squares_fit.py: where to sample the transfer). Point i's random
numbers hash (seed, first_index + i, stream) (hash_random.py), so the same mesh and
seed always give the same points.

Stratification: point i's position along the mesh's cumulative area is
(i + u_i) / count, so every triangle of area a gets floor or ceil of
count * a / total points (a triangle smaller than total / count may get none);
inside its triangle a point is uniform (Turk 1990, "Generating random points in
triangles": barycentrics (1 - sqrt r1, sqrt r1 (1 - r2), sqrt r1 r2)).
"""

import numpy as np

from .hash_random import uniform_floats


def triangle_areas(positions, triangles):
    """(t,) float64 areas of triangles (t, 3) of vertex indices into positions (v, 3)."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def has_area(positions, triangles):
    """Whether points can be placed on the triangles (t, 3) of positions (v, 3): their total area is above 0."""
    return bool(np.sum(triangle_areas(positions, triangles)) > 0)


def area_uniform_points(positions, triangles, count, seed, stream=0, first_index=0):
    """``count`` stratified area-uniform points on the triangles.

    Parameters
    ----------
    positions : (v, 3) float, vertex positions.
    triangles : (t, 3) int, vertex indices.
    count : int >= 0.
    seed : int; stream : int, which of the caller's independent point sets (three
        consecutive hash streams from ``stream`` are used).
    first_index : int, the hash index of point 0.
    Returns
    -------
    triangle : (count,) int64, the triangle of each point (never a zero-area one).
    barycentric : (count, 3) float64, weights of the triangle's three corners (sum 1).
    Raises ValueError when count > 0 and the triangles have no area.
    """
    areas = triangle_areas(positions, triangles)
    cumulative = np.cumsum(areas)            # sequential: deterministic
    total = float(cumulative[-1]) if cumulative.size else 0.0
    if count and not total > 0:
        raise ValueError("cannot place points on a mesh whose triangles have no area")
    index = np.arange(first_index, first_index + count, dtype=np.int64)
    u = (np.arange(count, dtype=np.float64) + uniform_floats(seed, index, stream)) / max(count, 1)
    # side='right' never picks a zero-area triangle: its cumulative area equals its predecessor's.
    triangle = np.minimum(np.searchsorted(cumulative, u * total, side="right"), len(areas) - 1)
    root = np.sqrt(uniform_floats(seed, index, stream + 1))
    r2 = uniform_floats(seed, index, stream + 2)
    barycentric = np.stack([1.0 - root, root * (1.0 - r2), root * r2], axis=1)
    return triangle.astype(np.int64), barycentric


def interpolate_on_triangles(values, triangle_elements, triangle, barycentric):
    """Values (n, k) at points: the barycentric blend of their triangle's three elements' values.

    values : (e, k) float, per element (vertex or corner).
    triangle_elements : (t, 3) int, the elements of each triangle's corners; -1 is an
        element with no value (contributes 0, as it is written).
    triangle : (n,) int; barycentric : (n, 3) float, as area_uniform_points returns.
    """
    v = np.asarray(values, dtype=np.float64)
    elements = np.asarray(triangle_elements, dtype=np.int64)[triangle]  # (n, 3)
    b = np.asarray(barycentric, dtype=np.float64)
    out = np.zeros((elements.shape[0], v.shape[1]))
    for corner in range(3):                                             # b0 v0 + b1 v1 + b2 v2, in that order
        index = elements[:, corner]
        present = index >= 0
        out += np.where(present, b[:, corner], 0.0)[:, None] * v[np.where(present, index, 0)]
    return out


def interpolated_normals(corner_normals, triangle_corners, triangle, barycentric):
    """(n, 3) unit shading normals at points (corner normals blended, then normalised) and (n,) bool usable.

    A point whose blended normal has (near) zero length is not usable; its row is 0.
    """
    blended = interpolate_on_triangles(corner_normals, triangle_corners, triangle, barycentric)
    lengths = np.linalg.norm(blended, axis=1)
    usable = np.isfinite(lengths) & (lengths > 1e-12)
    unit = np.where(usable[:, None], blended / np.where(usable, lengths, 1.0)[:, None], 0.0)
    return unit, usable


def point_positions(positions, triangles, triangle, barycentric):
    """(n, 3) float64 positions of points given by triangle and barycentrics."""
    return interpolate_on_triangles(positions, triangles, triangle, barycentric)


def surface_trace_options(positions, triangles, triangle, normals):
    """The tracer's per-point geometry for points inside triangles: spacing and face normals.

    For a point inside a triangle its own face is that triangle: ``face_normals``
    (n, 3) is the triangle's unit geometric normal, turned to the side of the
    point's shading normal (n, 3) (so a mirrored winding cannot flip it), and
    ``spacing`` (n,) the triangle's mean edge length (the local scale of the ray
    lift). No ``inward`` move: a point inside its triangle is on no seam.
    """
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)[triangle]
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    cross = np.cross(b - a, c - a)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    geometric = np.divide(cross, length, out=np.array(normals, dtype=np.float64), where=length > 0)
    geometric *= np.where(np.sum(geometric * normals, axis=1, keepdims=True) < 0, -1.0, 1.0)
    spacing = (np.linalg.norm(b - a, axis=1) + np.linalg.norm(c - b, axis=1) + np.linalg.norm(a - c, axis=1)) / 3.0
    return {"spacing": spacing, "face_normals": geometric}


def point_trace_options(samples):
    """The tracer's per-point geometry a SamplePoints carries (spacing, inward, face_normals), those it has.

    Sample points that carry no such geometry give none, and the tracer lifts rays
    by its defaults; see surface_trace_options for points inside triangles.
    """
    names = ("spacing", "inward", "face_normals")
    return {name: getattr(samples, name) for name in names if getattr(samples, name, None) is not None}

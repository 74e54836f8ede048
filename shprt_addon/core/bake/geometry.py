"""Local geometry of a bake's meshes: triangle areas, degenerate triangles, each vertex's spacing. No bpy use.

Everything here follows the local scale of the mesh (a triangle's own edges, a
vertex's one-ring), never the scene's size, so a small object baked beside a
large one (a prop on a 10 km terrain) is treated exactly as when baked alone, and
scaling a scene by a power of two scales every length here exactly.
"""

import numpy as np

from ..vector_rows import row_cross, row_dots, row_max, row_norms

#: A triangle is degenerate (zero area: it can block no ray, and Blender gives it
#: the arbitrary normal +Z) when its area is at most this fraction of its longest
#: edge squared, i.e. its height is below 2e-12 of its length: far below what
#: float32 vertex coordinates resolve, so only triangles whose corners are collinear
#: (up to float64 rounding of the world transform) are cut, at any size.
DEGENERATE_AREA_FRACTION = 1e-12


def triangle_areas(positions, triangles):
    """(t,) float64 areas of triangles (t, 3) of vertex indices into positions (v, 3)."""
    positions = np.asarray(positions, dtype=np.float64)
    a, b, c = positions[triangles[:, 0]], positions[triangles[:, 1]], positions[triangles[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def triangle_edge_lengths(positions, triangles):
    """(t, 3) float64 lengths of each triangle's edges (v0 v1, v1 v2, v2 v0)."""
    positions = np.asarray(positions, dtype=np.float64)
    out = np.empty((triangles.shape[0], 3))
    for k in range(3):              # one (t, 3) difference at a time: no (t, 3, 3) copies
        out[:, k] = np.linalg.norm(positions[triangles[:, (k + 1) % 3]] - positions[triangles[:, k]], axis=1)
    return out


class TriangleShapes:
    """Areas, edge lengths, the degenerate mask, winding normals and centroids of a triangle set, computed once.

    Attributes
    ----------
    areas : (t,) float64.
    edges : (t, 3) float64 edge lengths (v0 v1, v1 v2, v2 v0).
    degenerate : (t,) bool, area <= DEGENERATE_AREA_FRACTION * longest edge^2
        (a triangle with all three corners on one point is degenerate too).
    cross : (t, 3) float64, (v1 - v0) x (v2 - v0): the right-hand normal, twice the area long.
    centroids : (t, 3) float64, (v0 + v1 + v2) / 3; None unless asked for (``centroids=True``).

    The corners are gathered once and every figure is computed from them with the same
    operations, in the same order, as triangle_areas, triangle_edge_lengths and a mean
    over the corners (the slow, obvious twins: tests/core/test_geometry.py holds them
    equal bit for bit), so the bake's bits do not depend on which is used.
    """

    def __init__(self, positions, triangles, centroids=False):
        triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        positions = np.asarray(positions, dtype=np.float64)
        a, b, c = positions[triangles[:, 0]], positions[triangles[:, 1]], positions[triangles[:, 2]]
        ab = b - a
        self.cross = row_cross(ab, c - a)
        self.areas = 0.5 * row_norms(self.cross)
        self.edges = np.empty((triangles.shape[0], 3))
        self.edges[:, 0] = row_norms(ab)
        del ab
        self.edges[:, 1] = row_norms(c - b)
        self.edges[:, 2] = row_norms(a - c)
        self.centroids = None
        if centroids:
            a += b                   # the mean over corners adds them in order, then divides
            a += c
            a /= 3.0
            self.centroids = a
        longest = row_max(self.edges)
        self.degenerate = self.areas <= DEGENERATE_AREA_FRACTION * longest * longest


def degenerate_triangles(positions, triangles):
    """(t,) bool: the degenerate triangles (DEGENERATE_AREA_FRACTION) of a triangle set."""
    return TriangleShapes(positions, triangles).degenerate


def vertices_only_on_degenerate(triangles, degenerate, vertex_count):
    """(v,) bool: vertices used by some triangle, but only by degenerate ones."""
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    used = np.zeros(vertex_count, dtype=bool)
    used[triangles.ravel()] = True
    on_good = np.zeros(vertex_count, dtype=bool)
    on_good[triangles[~degenerate].ravel()] = True
    return used & ~on_good


def vertex_spacing(triangles, shapes, vertex_count):
    """(v,) float64: the mean length of the edges around each vertex (its one-ring's scale).

    Each non-degenerate triangle adds its two edges that meet at a vertex to that
    vertex (an edge shared by two triangles counts twice, so the mean weights the
    ring evenly). 0 for a vertex on no non-degenerate triangle.
    """
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    good = ~shapes.degenerate
    tris, edges = triangles[good], shapes.edges[good]
    # Corner k of a triangle touches edges k (v_k v_k+1) and k - 1 (v_k-1 v_k).
    touching = edges + np.roll(edges, 1, axis=1)                # (t, 3) per corner
    total = np.bincount(tris.ravel(), weights=touching.ravel(), minlength=vertex_count)
    count = np.bincount(tris.ravel(), minlength=vertex_count) * 2.0
    return np.divide(total, count, out=np.zeros(vertex_count), where=count > 0)


def drop_degenerate(vertices, triangles, known=()):
    """The non-degenerate triangles of a merged set, and how many were dropped.

    known : degenerate masks already computed for the first triangles of the set, in
        order (the baked meshes' own, measured with their spacing); only the rest are
        measured here, so no triangle's area is computed twice in a bake.
    """
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    known = [np.asarray(mask, dtype=bool) for mask in known]
    head = sum(mask.shape[0] for mask in known)
    rest = degenerate_triangles(vertices, triangles[head:])
    degenerate = np.concatenate(known + [rest]) if known else rest
    return triangles[~degenerate], int(degenerate.sum())


def towards_own_faces(point_positions, point_normals, triangle_points, triangles, vertex_positions, keep,
                      shapes=None):
    """(p, 3) float64: from each traced point towards the centre of its own faces, in its tangent plane.

    Cycles bakes a vertex not at the vertex but nudged towards the centre of the
    triangle it is baked on (kernel/integrator/init_from_bake.h,
    bake_offset_towards_center): a ray origin exactly on a mesh's border lies in the
    plane of whatever separate mesh meets it there (a wall meeting a floor), and
    float32 rounding puts it on the outside half the time, so half its hemisphere
    escapes through the seam. The bake moves each origin a short way along this
    vector (core/bake/transfer.py), which puts it inside its own faces and so on the
    inner side of any neighbour meeting them at more than 45 degrees.

    point_positions, point_normals : (p, 3) float64, unit normals.
    triangle_points : (t, 3) int64, the traced point of each triangle corner (-1: none).
    triangles : (t, 3) int64 vertex indices into vertex_positions (v, 3).
    keep : (t,) bool, the triangles to use (the non-degenerate ones).
    shapes : optional TriangleShapes of these triangles, with centroids (the same bits, not
        gathered again).
    The vector is the mean of the point's triangles' centroids minus the point, with
    its normal component removed (a move along the normal is the lift's job); its
    length is the distance available, 0 where the faces surround the point evenly.
    """
    if shapes is None:
        vertex_positions = np.asarray(vertex_positions, dtype=np.float64)
        centroids = vertex_positions[triangles[keep]].mean(axis=1)              # (t', 3)
    else:
        centroids = _kept(shapes.centroids, keep)
    sums, weights = _sum_per_point(centroids, _kept(triangle_points, keep), point_positions.shape[0])
    mean = np.divide(sums, weights[:, None], out=point_positions.copy(), where=weights[:, None] > 0)
    to_centre = mean - point_positions
    return to_centre - row_dots(to_centre, point_normals)[:, None] * point_normals


def own_face_normals(point_normals, triangle_points, triangles, vertex_positions, keep, winding=1.0, shapes=None):
    """(p, 3) float64 unit: the area-weighted mean geometric normal of each traced point's own faces.

    The geometric side of the surface at the point, as Cycles uses a triangle's Ng
    beside its shading normal N: the ray lift goes along it and a ray leaving below
    its plane counts as blocked (core/bake/transfer.py). A point with no usable face
    keeps its shading normal. Same arguments as towards_own_faces (shapes: its cross
    products); winding -1.0 turns the right-hand normals round (a mirroring world matrix
    reverses the winding).
    """
    if shapes is None:
        vertex_positions = np.asarray(vertex_positions, dtype=np.float64)
        tris = triangles[keep]
        a, b, c = vertex_positions[tris[:, 0]], vertex_positions[tris[:, 1]], vertex_positions[tris[:, 2]]
        cross = np.cross(b - a, c - a)
    else:
        cross = _kept(shapes.cross, keep)
    if winding != 1.0:             # 1.0 * x is x, bit for bit: no pass for the usual winding
        cross = winding * cross
    sums, _ = _sum_per_point(cross, _kept(triangle_points, keep), point_normals.shape[0])
    length = row_norms(sums)[:, None]
    return np.divide(sums, length, out=np.array(point_normals, dtype=np.float64), where=length > 0)


def _kept(rows, keep):
    """rows[keep], without the copy when every row is kept."""
    return rows if keep.all() else rows[keep]


def _sum_per_point(per_triangle, triangle_points, count):
    """((p, 3) sums of a (t, 3) per-triangle value over each point's triangle corners, (p,) counts).

    Corner by corner (no (3t, 3) repeated copy), one bincount per component (each adds its
    values in the triangles' order); with every corner owned (the usual case) no copies at all.
    """
    sums, counts = np.zeros((count, 3)), np.zeros(count)
    for corner in range(3):
        slots = triangle_points[:, corner]
        valid = slots >= 0
        if valid.all():
            owners, values = slots, per_triangle
        else:
            owners, values = slots[valid], per_triangle[valid]
        counts += np.bincount(owners, minlength=count)
        for k in range(3):
            sums[:, k] += np.bincount(owners, weights=values[:, k], minlength=count)
    return sums, counts

"""Which points a bake must trace: one per vertex, or one per distinct corner normal. No bpy use.

Where every corner of a vertex shares one normal (smooth shading), a vertex needs
one transfer vector and the attributes live in the POINT domain. Where a vertex's
corners have different normals (hard edges, custom split normals) the transfer
differs per corner, and the mesh's attributes live in the CORNER domain; even
then, corners of a vertex that share a normal share one traced point, so only
what the mesh requires is traced.
"""

import numpy as np

from ..vector_rows import row_norms
from .geometry import own_face_normals, towards_own_faces

#: Two corner normals of a vertex count as one when their components differ by
#: less than this: Blender computes a smooth vertex's corner normals identically,
#: so real splits differ by far more (a 1-degree crease is 1.7e-2).
NORMAL_SPLIT_TOLERANCE = 1e-6


class SamplePoints:
    """The points to trace for one mesh and how results go back to its elements.

    Attributes
    ----------
    domain : 'POINT' or 'CORNER'.
    positions : (p, 3) float64 and normals : (p, 3) float64, unit; the points traced.
    element_to_point : (e,) int64, for each vertex (POINT) or corner (CORNER) the
        index of its traced point, or -1 where there is none (a loose vertex or a
        degenerate normal: its transfer is written as 0).
    degenerate : int, elements with no usable normal.
    vertices : (p,) int64, the vertex each point lies on.
    inward : (p, 3) float64 or None, from each point towards the centre of its own faces
        in its tangent plane (core/bake/geometry.py: towards_own_faces); None when the
        triangles were not given.
    face_normals : (p, 3) float64 or None, the unit mean geometric normal of each point's
        own faces (core/bake/geometry.py: own_face_normals); None likewise.
    spacing : (p,) float64 or None, its vertex's spacing (core/bake/geometry.py:
        vertex_spacing), the local scale of the ray lift; None when not given.
    """

    def __init__(self, domain, positions, normals, element_to_point, degenerate, vertices=None, spacing=None):
        self.domain = domain
        self.positions, self.normals = positions, normals
        self.element_to_point = element_to_point
        self.degenerate = degenerate
        self.vertices, self.spacing = vertices, spacing
        self.inward = self.face_normals = None


def choose_sample_points(vertex_positions, corner_vertices, corner_normals, vertex_spacing=None, triangles=None,
                         triangle_corners=None, keep=None, winding=1.0, shapes=None):
    """Sample points of a mesh from its vertices, corners and corner normals.

    Parameters
    ----------
    vertex_positions : (v, 3) float64, world space.
    corner_vertices : (c,) int, the vertex of each corner.
    corner_normals : (c, 3) float64, world space (need not be normalised).
    vertex_spacing : optional (v,) float64, each vertex's spacing, carried to its points.
    triangles, triangle_corners : optional (t, 3) int64 vertex and corner indices of the
        mesh's triangles, and keep (t,) bool the ones to use: with them each point gets
        its ``inward`` vector and ``face_normals``; winding -1.0 where the triangles'
        right-hand normals point inwards (a mirroring world matrix); shapes, optional, their
        TriangleShapes with centroids (core/bake/geometry.py), so they are not gathered again.
    Returns
    -------
    SamplePoints.
    """
    samples = _choose_points(vertex_positions, corner_vertices, corner_normals, vertex_spacing)
    if triangles is not None:
        tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        corners = np.asarray(triangle_corners, dtype=np.int64).reshape(-1, 3)
        keep = np.ones(tris.shape[0], dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
        # The traced point of each triangle corner: by corner (CORNER domain) or by vertex.
        owners = samples.element_to_point[corners if samples.domain == 'CORNER' else tris]
        vertices = np.asarray(vertex_positions, dtype=np.float64).reshape(-1, 3)
        samples.inward = towards_own_faces(samples.positions, samples.normals, owners, tris, vertices, keep, shapes)
        samples.face_normals = own_face_normals(samples.normals, owners, tris, vertices, keep, winding, shapes)
    return samples


def _choose_points(vertex_positions, corner_vertices, corner_normals, vertex_spacing):
    positions = np.asarray(vertex_positions, dtype=np.float64).reshape(-1, 3)
    corners = np.asarray(corner_vertices, dtype=np.int64).ravel()
    normals = np.asarray(corner_normals, dtype=np.float64).reshape(-1, 3)
    first_of_vertex = first_corners(corners, positions.shape[0])
    if corners.size and np.array_equal(normals, normals[first_of_vertex[corners]]):
        # Smooth shading gives every corner of a vertex the same normal bit for bit (before
        # normalising, so after it too): one point per vertex, and only the first corners'
        # normals need normalising (the same values, row by row, as normalising them all).
        return _one_point_per_vertex(positions, normals, first_of_vertex, vertex_spacing)
    return _points_by_corner_normals(positions, corners, normals, first_of_vertex, vertex_spacing)


def _points_by_corner_normals(positions, corners, normals, first_of_vertex, vertex_spacing):
    """SamplePoints of any mesh: each corner's unit normal compared with its vertex's first corner's
    (the general path; on a smooth mesh it gives what _one_point_per_vertex gives, bit for bit)."""
    lengths = row_norms(normals)
    usable = np.isfinite(lengths) & (lengths > 1e-12)
    unit = np.where(usable[:, None], normals / np.where(usable, lengths, 1.0)[:, None], 0.0)
    # Is any vertex split? Compare each corner with the first corner of its vertex.
    reference = unit[first_of_vertex[corners]] if corners.size else unit
    # Smooth shading gives every corner of a vertex the same normal bit for bit: one
    # comparison settles it; only otherwise is each corner tested against the tolerance.
    split = (np.zeros(corners.shape[0], dtype=bool) if np.array_equal(unit, reference) else
             np.any(np.abs(unit - reference) > NORMAL_SPLIT_TOLERANCE, axis=1))
    if not np.any(split):
        has_corner = first_of_vertex >= 0
        good = has_corner & usable[np.where(has_corner, first_of_vertex, 0)]
        point_of_vertex = np.full(positions.shape[0], -1, dtype=np.int64)
        point_of_vertex[good] = np.arange(int(good.sum()))
        first = first_of_vertex[good]
        vertices = np.flatnonzero(good)
        return SamplePoints('POINT', positions[good], unit[first], point_of_vertex,
                            int(positions.shape[0] - good.sum()), vertices, _take(vertex_spacing, vertices))
    # CORNER domain: one point per distinct (vertex, normal) pair among usable corners.
    keys = np.column_stack([corners, np.round(unit / NORMAL_SPLIT_TOLERANCE).astype(np.int64)])
    good_corners = np.flatnonzero(usable)
    _, first_index, inverse = np.unique(keys[good_corners], axis=0, return_index=True, return_inverse=True)
    chosen = good_corners[first_index]
    corner_to_point = np.full(corners.shape[0], -1, dtype=np.int64)
    corner_to_point[good_corners] = inverse.ravel()
    vertices = corners[chosen]
    return SamplePoints('CORNER', positions[vertices], unit[chosen], corner_to_point,
                        int(corners.shape[0] - good_corners.size), vertices, _take(vertex_spacing, vertices))


def _one_point_per_vertex(positions, normals, first_of_vertex, vertex_spacing):
    """POINT-domain SamplePoints where every corner of a vertex has its first corner's normal."""
    has_corner = first_of_vertex >= 0
    first = normals[first_of_vertex[has_corner]]
    lengths = row_norms(first)
    usable = np.isfinite(lengths) & (lengths > 1e-12)
    good = has_corner.copy()
    good[has_corner] = usable
    unit = first[usable] / lengths[usable, None]
    point_of_vertex = np.full(positions.shape[0], -1, dtype=np.int64)
    point_of_vertex[good] = np.arange(int(good.sum()))
    vertices = np.flatnonzero(good)
    return SamplePoints('POINT', positions[good], unit, point_of_vertex, int(positions.shape[0] - good.sum()),
                        vertices, _take(vertex_spacing, vertices))


def _take(per_vertex, vertices):
    return None if per_vertex is None else np.asarray(per_vertex, dtype=np.float64)[vertices]


def first_corners(corner_vertices, vertex_count):
    """(v,) int64: the lowest corner index of each vertex, -1 for a vertex with no corner.

    One unbuffered minimum per corner (np.minimum.at) instead of a stable sort of all
    corners (the slow, obvious twin: tests/core/test_sample_points.py).
    """
    count = corner_vertices.shape[0]
    first = np.full(vertex_count, count, dtype=np.int64)
    np.minimum.at(first, corner_vertices, np.arange(count, dtype=np.int64))
    first[first == count] = -1
    return first


def scatter_to_elements(per_point, element_to_point):
    """(e, k) float64 of per-element values from (p, k) per-point values; unmapped elements get 0."""
    per_point = np.asarray(per_point, dtype=np.float64)
    out = np.zeros((element_to_point.shape[0], per_point.shape[1]))
    mapped = element_to_point >= 0
    out[mapped] = per_point[element_to_point[mapped]]
    return out

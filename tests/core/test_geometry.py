"""core/bake/geometry.py: degenerate triangles and vertex spacing follow the local scale, not the scene's."""

import numpy as np
import pytest

from shprt_addon.core.bake.geometry import (DEGENERATE_AREA_FRACTION, TriangleShapes, degenerate_triangles,
                                            drop_degenerate, towards_own_faces, triangle_areas, triangle_edge_lengths,
                                            vertex_spacing,
                                            vertices_only_on_degenerate)


def reference_spacing(positions, triangles, keep):
    """The slow obvious spacing: for each vertex, the mean length of the two edges of each kept triangle at it."""
    out = np.zeros(len(positions))
    for v in range(len(positions)):
        lengths = []
        for tri, k in zip(triangles, keep):
            if k and v in tri:
                i = list(tri).index(v)
                for j in (tri[(i + 1) % 3], tri[(i + 2) % 3]):
                    lengths.append(np.linalg.norm(positions[v] - positions[j]))
        out[v] = np.mean(lengths) if lengths else 0.0
    return out


def test_spacing_matches_the_reference_on_a_random_mesh():
    rng = np.random.default_rng(3)
    positions = rng.normal(size=(30, 3))
    triangles = np.array([rng.choice(30, 3, replace=False) for _ in range(50)])
    positions[triangles[7, 2]] = positions[triangles[7, 0]]      # one degenerate triangle
    shapes = TriangleShapes(positions, triangles)
    assert shapes.degenerate[7]          # (and any other triangle that had both those corners)
    np.testing.assert_allclose(vertex_spacing(triangles, shapes, 30),
                               reference_spacing(positions, triangles, ~shapes.degenerate), rtol=1e-12)


def test_spacing_of_a_grid_is_its_edges():
    """A unit right triangle fan: vertex 0's edges are 1, 1 (and 1, 1): spacing 1; the others see 1 and sqrt 2."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0]], float)
    triangles = np.array([[0, 1, 2], [0, 2, 3]])
    spacing = vertex_spacing(triangles, TriangleShapes(positions, triangles), 4)
    np.testing.assert_allclose(spacing, [1.0, (1 + 2 ** 0.5) / 2, (2 + 2 * 2 ** 0.5) / 4, (1 + 2 ** 0.5) / 2])


@pytest.mark.parametrize("exponent", [-30, 0, 30])
def test_degenerate_test_and_spacing_are_scale_free(exponent):
    """A 2 cm sliver-free triangle beside a 10 km one is not degenerate (the old rule, 1e-14 of the squared
    diagonal, cut it); collinear corners are degenerate at any size; a power-of-two scale scales the spacing
    exactly (bit for bit) and changes no mask."""
    s = 2.0 ** exponent
    positions = np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.02, 0],               # small
                          [-5e3, -5e3, -1], [5e3, -5e3, -1], [0, 5e3, -1],     # huge
                          [1, 1, 1], [1.5, 1.5, 1.5], [2, 2, 2]], float)       # collinear
    triangles = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    assert degenerate_triangles(positions * s, triangles).tolist() == [False, False, True]
    unit = TriangleShapes(positions, triangles)
    scaled = TriangleShapes(positions * s, triangles)
    assert np.array_equal(vertex_spacing(triangles, scaled, 9), vertex_spacing(triangles, unit, 9) * s)


def test_a_thin_but_real_triangle_is_kept():
    """Height 1e-9 of its length is thin, but 1000 times above DEGENERATE_AREA_FRACTION's 2e-12: kept."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-9, 0]])
    area = triangle_areas(positions, np.array([[0, 1, 2]]))[0]
    assert area > DEGENERATE_AREA_FRACTION and not degenerate_triangles(positions, np.array([[0, 1, 2]]))[0]


def test_drop_degenerate_uses_known_masks_for_the_first_parts():
    """The first part's mask is taken as given (here deliberately 'wrong', so its use shows); the rest measured."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]], float)
    triangles = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 1]])
    kept, dropped = drop_degenerate(positions, triangles, known=[np.array([True])])
    assert kept.tolist() == [[0, 2, 1]] and dropped == 2


def test_vertices_only_on_degenerate():
    triangles = np.array([[0, 1, 2], [2, 3, 4]])
    only = vertices_only_on_degenerate(triangles, np.array([False, True]), 6)
    assert only.tolist() == [False, False, False, True, True, False]


def test_towards_own_faces_points_into_the_mesh_at_its_border_and_nowhere_inside():
    """On a flat 4 x 4 grid (z = 0, normals +Z): a border vertex's vector points into the grid, in its plane;
    an interior vertex of the symmetric grid gets (nearly) none."""
    n = 4
    xs = np.linspace(0.0, 1.0, n + 1)
    x, y = np.meshgrid(xs, xs)
    positions = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1),
                                np.stack([a, b, c], 1), np.stack([b, d, c], 1)])     # both diagonals: symmetric
    normals = np.tile([0.0, 0.0, 1.0], (len(positions), 1))
    inward = towards_own_faces(positions, normals, triangles, triangles, positions, np.ones(len(triangles), bool))
    assert np.all(inward[:, 2] == 0.0)
    left_border = np.flatnonzero((positions[:, 0] == 0.0) & (positions[:, 1] > 0) & (positions[:, 1] < 1))
    assert np.all(inward[left_border, 0] > 0.05) and np.allclose(inward[left_border, 1], 0.0)
    interior = np.flatnonzero((positions[:, 0] > 0) & (positions[:, 0] < 1) & (positions[:, 1] > 0)
                              & (positions[:, 1] < 1))
    assert np.abs(inward[interior]).max() < 1e-12


def random_mesh_with_holes(seed):
    """(positions (200, 3), triangles (400, 3), triangle_points (400, 3) with some -1, keep (400,) bool)."""
    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(200, 3)) * 10.0 ** rng.uniform(-3, 3, (200, 1))    # many scales: rounding shows
    triangles = np.array([rng.choice(200, 3, replace=False) for _ in range(400)])
    points = rng.integers(-1, 150, triangles.shape)                                  # -1: a corner with no point
    keep = rng.random(400) > 0.1
    return positions, triangles, points, keep


def test_triangle_shapes_are_the_obvious_formulas_bit_for_bit():
    """TriangleShapes gathers the corners once; each figure must still be exactly what the slow, separate
    formulas give (the bake's bits depend on it): areas, edge lengths, the cross product, the centroids."""
    positions, triangles, _, _ = random_mesh_with_holes(5)
    shapes = TriangleShapes(positions, triangles, centroids=True)
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    np.testing.assert_array_equal(shapes.areas, triangle_areas(positions, triangles))
    np.testing.assert_array_equal(shapes.edges, triangle_edge_lengths(positions, triangles))
    np.testing.assert_array_equal(shapes.cross, np.cross(b - a, c - a))
    np.testing.assert_array_equal(shapes.centroids, positions[triangles].mean(axis=1))
    assert TriangleShapes(positions, triangles).centroids is None


def test_sums_per_point_are_the_unbuffered_sums_bit_for_bit():
    """_sum_per_point's one bincount per corner adds each point's values in the same order as
    np.add.at, corner by corner (the slow, obvious twin): same bits, and -1 corners are skipped."""
    from shprt_addon.core.bake.geometry import _sum_per_point
    positions, triangles, points, _ = random_mesh_with_holes(6)
    values = positions[triangles[:, 0]]
    sums, counts = _sum_per_point(values, points, 150)
    expected, expected_counts = np.zeros((150, 3)), np.zeros(150)
    for corner in range(3):
        valid = points[:, corner] >= 0
        partial = np.zeros((150, 3))
        np.add.at(partial, points[valid, corner], values[valid])
        expected += partial
        np.add.at(expected_counts, points[valid, corner], 1.0)
    np.testing.assert_array_equal(sums, expected)
    np.testing.assert_array_equal(counts, expected_counts)
    assert counts.sum() == np.count_nonzero(points >= 0)


@pytest.mark.parametrize("winding", [1.0, -1.0])
def test_own_faces_from_shapes_are_the_gathered_ones_bit_for_bit(winding):
    """towards_own_faces and own_face_normals given the TriangleShapes answer as when they gather the
    triangles themselves, with some triangles not kept and some corners without a point."""
    from shprt_addon.core.bake.geometry import own_face_normals
    positions, triangles, points, keep = random_mesh_with_holes(7)
    rng = np.random.default_rng(8)
    point_positions = rng.normal(size=(150, 3))
    normals = rng.normal(size=(150, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    shapes = TriangleShapes(positions, triangles, centroids=True)
    for mask in (keep, np.ones(len(triangles), bool)):
        np.testing.assert_array_equal(
            towards_own_faces(point_positions, normals, points, triangles, positions, mask, shapes),
            towards_own_faces(point_positions, normals, points, triangles, positions, mask))
        np.testing.assert_array_equal(
            own_face_normals(normals, points, triangles, positions, mask, winding, shapes),
            own_face_normals(normals, points, triangles, positions, mask, winding))

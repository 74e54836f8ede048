"""Choosing the points a bake traces: POINT where normals agree, CORNER only where they split."""

import numpy as np

from shprt_addon.core.bake.trace_points import choose_sample_points, scatter_to_elements


def cube_corners(smooth):
    """A unit cube's 24 corners; flat normals (split) or one averaged normal per vertex (smooth)."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = [((0, 1, 3, 2), (-1, 0, 0)), ((4, 6, 7, 5), (1, 0, 0)), ((0, 4, 5, 1), (0, -1, 0)),
             ((2, 3, 7, 6), (0, 1, 0)), ((0, 2, 6, 4), (0, 0, -1)), ((1, 5, 7, 3), (0, 0, 1))]
    corners = np.array([i for f, _ in faces for i in f])
    normals = np.array([n for f, n in faces for _ in f], float)
    if smooth:
        normals = v[corners] / np.sqrt(3)
    return v, corners, normals


def test_smooth_mesh_uses_point_domain_one_point_per_vertex():
    v, c, n = cube_corners(smooth=True)
    s = choose_sample_points(v, c, n)
    assert s.domain == 'POINT' and s.positions.shape == (8, 3) and s.degenerate == 0
    np.testing.assert_allclose(s.positions, v)


def test_flat_cube_uses_corner_domain_one_point_per_vertex_and_face_normal():
    v, c, n = cube_corners(smooth=False)
    s = choose_sample_points(v, c, n)
    assert s.domain == 'CORNER' and s.positions.shape == (24, 3)
    np.testing.assert_allclose(s.normals[s.element_to_point], n)
    np.testing.assert_allclose(s.positions[s.element_to_point], v[c])


def test_corners_sharing_a_normal_share_a_point():
    """A split mesh traces one point per distinct (vertex, normal): a hard edge on one side only."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.]])
    c = np.array([0, 1, 2, 1, 3, 2])
    n = np.array([[0, 0, 1.]] * 3 + [[0, 0.6, 0.8], [0, 0.6, 0.8], [0, 0.6, 0.8]])
    s = choose_sample_points(v, c, n)
    assert s.domain == 'CORNER' and s.positions.shape[0] == 6   # vertices 1, 2 split; 0 and 3 single
    n[3:] = [0, 0, 1]
    assert choose_sample_points(v, c, n).positions.shape[0] == 4


def test_loose_vertices_and_zero_normals_are_counted_and_get_zero():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5.]])     # vertex 3 is loose
    c = np.array([0, 1, 2])
    n = np.array([[0, 0, 1.], [0, 0, 1], [0, 0, 1]])
    s = choose_sample_points(v, c, n)
    assert s.domain == 'POINT' and s.degenerate == 1 and s.element_to_point[3] == -1
    out = scatter_to_elements(np.ones((3, 9)), s.element_to_point)
    assert np.all(out[3] == 0) and np.all(out[:3] == 1)
    s = choose_sample_points(v, c, np.array([[0, 0, 1.], [0, 0, 0], [0, 0, 1]]))
    assert s.degenerate == 2           # the zero-normal vertex and the loose one


def test_first_corners_is_the_lowest_corner_of_each_vertex():
    """first_corners (one np.minimum.at) against the obvious loop: the lowest corner index of each
    vertex, -1 for vertices no corner uses, on a shuffled corner list with repeats and gaps."""
    from shprt_addon.core.bake.trace_points import first_corners
    rng = np.random.default_rng(7)
    corners = rng.integers(0, 40, size=300)          # vertices 40..49 and some below 40 unused
    expected = np.full(50, -1)
    for index, vertex in enumerate(corners):
        if expected[vertex] == -1:
            expected[vertex] = index
    np.testing.assert_array_equal(first_corners(corners, 50), expected)
    np.testing.assert_array_equal(first_corners(np.zeros(0, dtype=np.int64), 3), [-1, -1, -1])


def test_smooth_shortcut_gives_the_general_paths_points_bit_for_bit():
    """A smooth mesh (every corner of a vertex with its first corner's normal) takes the shortcut that
    normalises only the first corners; the general corner-by-corner path must give the same points, normals
    and mapping bit for bit, with a zero normal, a NaN-free loose vertex and unnormalised normals in it."""
    from shprt_addon.core.bake import trace_points
    rng = np.random.default_rng(11)
    positions = rng.normal(size=(40, 3))
    per_vertex = rng.normal(size=(40, 3)) * rng.uniform(0.1, 10, (40, 1))        # not unit length
    per_vertex[5] = 0.0                                                         # a zero normal: degenerate
    corners = np.concatenate([rng.permutation(39), rng.integers(0, 39, 80)])    # vertex 39: no corner (loose)
    normals = per_vertex[corners]
    first = trace_points.first_corners(corners, 40)
    fast = trace_points._one_point_per_vertex(positions, normals, first, np.arange(40.0))
    general = trace_points._points_by_corner_normals(positions, corners, normals, first, np.arange(40.0))
    assert fast.domain == general.domain == 'POINT' and fast.degenerate == general.degenerate == 2
    for name in ("positions", "normals", "element_to_point", "vertices", "spacing"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(general, name))
    assert trace_points._choose_points(positions, corners, normals, None).positions.shape == (38, 3)

"""The least-squares vertex fit as one dense weighted least-squares problem: slow, obvious. No bpy use.

The reference for core/bake/least_squares_fit.py (tests hold the sparse CG solve
to it on small meshes). Rows: one per surface sample s, sqrt(w_s) times its
barycentric blend of the unknowns = sqrt(w_s) f_s; one per unknown u,
sqrt(beta A_u + floor) x_u = sqrt(beta A_u + floor) f_u. numpy's lstsq solves it.
"""

import numpy as np

from ..core.bake.least_squares_fit import PULL_FLOOR


def dense_least_squares(unknowns, triangle_unknowns, triangle_areas, sample_triangle, sample_barycentric,
                        sample_weights, pull, sample_values, vertex_values):
    """(U, k) fitted values; arguments as LeastSquaresSystem and its right_hand_side take them."""
    corners = np.asarray(triangle_unknowns, dtype=np.int64)
    rows = np.zeros((len(sample_triangle), unknowns))
    for s, t in enumerate(sample_triangle):
        for c in range(3):
            if corners[t, c] >= 0:
                rows[s, corners[t, c]] += sample_barycentric[s][c]
    lumped = np.zeros(unknowns)
    for t, area in enumerate(triangle_areas):
        for c in range(3):
            if corners[t, c] >= 0:
                lumped[corners[t, c]] += area / 3.0
    pull_weights = pull * lumped + max(PULL_FLOOR * lumped.mean(), 1e-300)
    root_w = np.sqrt(np.asarray(sample_weights, dtype=np.float64))[:, None]
    root_pull = np.sqrt(pull_weights)[:, None]
    matrix = np.vstack([root_w * rows, np.diag(root_pull[:, 0])])
    rhs = np.vstack([root_w * np.asarray(sample_values, dtype=np.float64),
                     root_pull * np.asarray(vertex_values, dtype=np.float64)])
    return np.linalg.lstsq(matrix, rhs, rcond=None)[0]

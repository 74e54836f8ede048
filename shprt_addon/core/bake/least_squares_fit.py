"""Least-squares vertex values: the interpolated transfer fitted to samples over the surface. No bpy use.

Kavan, Bargteil and Sloan, "Least Squares Vertex Baking" (EGSR 2011): a renderer
shows x_i, the values at a mesh's vertices, through linear interpolation
f~(p) = sum_i phi_i(p) x_i (phi_i the barycentric hat functions). Instead of
x_i = f(v_i), choose x to minimise the integrated squared difference

    integral over the surface of |f~(p) - f(p)|^2 dA                        (their eq. 2)

estimated at sample points s with area weights w_s = (total area) / (samples),
plus a regulariser, so that a vertex whose triangles hold few or no samples stays
defined. The regulariser here pulls each unknown towards its own traced value f_u
(the point bake's value, traced at the vertex), scaled by its lumped area
A_u = sum of a third of its triangles' areas:

    E(x) = sum_s w_s |sum_i phi_i(s) x_i - f_s|^2 + beta sum_u A_u |x_u - f_u|^2

A pull rather than a Laplacian: a transfer that is linear over each triangle makes
both terms zero at once, so it is reproduced exactly for any beta (a Laplacian
would flatten it), and a vertex with no samples gets its traced value, not a
neighbours' average across a crease. beta is chosen in docs/NOTES-surface.md.

Normal equations (sparse, symmetric positive definite since every A_u > 0):

    (B^T W B + beta Lambda) x = B^T W f + beta Lambda f_v

B (samples, unknowns) has three barycentric entries per row, so B^T W B is a sum
of one 3 x 3 block per triangle, G_t = sum_{s in t} w_s b_s b_s^T (the sampled
mass matrix of linear elements); it is assembled once over the triangle corners
(the index pairs sorted, one key per edge, and a bincount of the terms) into sparse rows, and a
product with it is one gather and a short sum per row (ELLPACK layout). Conjugate gradients with
a Jacobi preconditioner solve every coefficient (column) at once; all sums are
sequential (bincount, fixed order), so a solve is deterministic.

Unknowns are what core/bake/trace_points.py traces: vertices (POINT domain) or
distinct (vertex, normal) pairs (CORNER domain). A hard edge keeps its
discontinuity: its two sides' corners are different unknowns and no triangle
couples them; corners of a vertex with equal normals share one unknown.
"""

import copy

import numpy as np

#: CG stops when every column's residual is below this fraction of its right-hand
#: side's norm (in the Jacobi-scaled norm). The system's condition number after
#: Jacobi scaling is a few hundred at most on meshes with sampled triangles (the
#: pull bounds it below), so the solution's relative error stays below ~1e-6: far
#: below the samples' noise, and near the float32 attributes' own rounding.
CG_RELATIVE_RESIDUAL = 1e-8

#: More iterations than this means the system is far worse than any mesh gives.
CG_MAX_ITERATIONS = 5000

#: Entries per row kept in the product's ELLPACK table: a vertex of valence 6 has 7;
#: rows longer than this (fans, poles) put the rest in a short tail.
ELL_WIDTH = 16

#: Rows per block of the product: a block's gathered values (rows x 16 x 9 float64)
#: stay within a few megabytes.
APPLY_BLOCK_ROWS = 4096

#: A floor on each unknown's pull weight, as a fraction of the mean lumped area:
#: keeps the system definite for an unknown whose triangles all have (near) zero
#: area, yet far too small to change any other value.
PULL_FLOOR = 1e-9


class SparsePattern:
    """Where one mesh's normal-equation matrix has non-zero entries: from the triangle corners alone.

    Samples and the pull change the values, never the positions, so a fit that solves several
    systems on one mesh (the held-out choice in core/bake/fit_bake.py) sorts the 9 t corner
    pairs once (a sort, one key per edge: the costly step) and each system is then bincounts and a scatter.

    Parameters: unknowns U; triangle_unknowns (t, 3) int, -1 for an element with no value.
    Attributes: corners (t, 3) int64 (-1 -> U, a padding unknown held at 0), valid (t, 3) bool,
    rows, columns (m,) int64 sorted by row then column, and the index maps described inline.
    """

    def __init__(self, unknowns, triangle_unknowns):
        self.unknowns = int(unknowns)
        corners = np.asarray(triangle_unknowns, dtype=np.int64).reshape(-1, 3)
        self.valid = corners >= 0                                    # (t, 3)
        self.corners = np.where(self.valid, corners, self.unknowns)  # -1 -> a padding unknown held at 0
        # Every triangle adds G_t[i, j] at (corner i's unknown, corner j's unknown), and the pull adds
        # its weight on the diagonal. _entries_of_pairs sorts the pairs; bincount sums each pair's terms in
        # triangle order, so the matrix is the same bits every time.
        rows = np.repeat(self.corners, 3, axis=1).ravel()                        # (t * 9,) i of (i, j)
        columns = np.tile(self.corners, (1, 3)).ravel()                          # j
        keep = (rows < self.unknowns) & (columns < self.unknowns)                # (t * 9,) bool
        # The triangles with a value at some corner; the matrix's terms come from their 9 pairs only.
        self.triangles = np.flatnonzero(self.valid.any(axis=1))                 # (t',) int64
        self.local_keep = keep.reshape(-1, 9)[self.triangles].ravel()           # (t' * 9,) bool
        unique, self.inverse = _entries_of_pairs(rows[keep], columns[keep], self.unknowns)   # term -> entry
        self.entries = unique.shape[0]
        self.rows, self.columns = unique // max(self.unknowns, 1), unique % max(self.unknowns, 1)
        self.diagonal_entries = np.flatnonzero(self.rows == self.columns)        # (U,) every row has one
        # ELLPACK layout for the product: row u's first ELL_WIDTH entries in (U, width) tables (padding:
        # column 0, value 0), the entries beyond (a vertex of very high valence) in a short tail.
        starts = np.searchsorted(self.rows, np.arange(self.unknowns))
        position = np.arange(self.rows.shape[0]) - starts[self.rows]
        self.width = int(min(ELL_WIDTH, position.max() + 1)) if position.size else 1
        self.in_table = position < self.width
        self.table_position = position[self.in_table]
        self.table_columns = np.zeros((self.unknowns, self.width), dtype=np.int64)
        self.table_columns[self.rows[self.in_table], self.table_position] = self.columns[self.in_table]


def _entries_of_pairs(rows, columns, unknowns):
    """The sorted distinct keys row * U + column of a triangle set's corner pairs and every diagonal (u, u), and
    each term's entry: np.unique(concatenate([rows * U + columns, arange(U) * (U + 1)]), return_inverse=True),
    the same arrays, but sorting only one key per edge (the sort of all 9 pairs per triangle was the pattern's
    cost).

    rows, columns : (m,) int64, a triangle's 9 corner pairs each (both corners valid), so every (i, j) with
    i != j comes with its (j, i). Returns (keys (entries,) int64, inverse (m + U,) int64).
    """
    size = max(int(unknowns), 1)
    upper, lower = rows < columns, rows > columns
    diagonal = ~(upper | lower)
    edges, edge_of_upper = np.unique(rows[upper] * size + columns[upper], return_inverse=True)  # (E,) i < j
    edge_of_lower = np.searchsorted(edges, columns[lower] * size + rows[lower])   # (j, i) of its (i, j)
    first, second = edges // size, edges % size
    keys = np.concatenate([np.arange(unknowns, dtype=np.int64) * (size + 1), edges, second * size + first])
    order = np.argsort(keys)                                                      # distinct keys
    rank = np.empty(keys.shape[0], dtype=np.int64)
    rank[order] = np.arange(keys.shape[0])
    inverse = np.empty(rows.shape[0], dtype=np.int64)
    inverse[diagonal] = rank[rows[diagonal]]
    inverse[upper] = rank[unknowns + edge_of_upper.ravel()]
    inverse[lower] = rank[unknowns + edges.shape[0] + edge_of_lower]
    return keys[order], np.concatenate([inverse, rank[:unknowns]])


class SampledProblem:
    """One mesh's fit reduced to the unknowns that the samples' triangles touch.

    An unknown with no sampled triangle has no data term: its row of the normal equations is
    its pull alone, coupled to no other, so its solution is its traced value exactly. Solving
    only the touched unknowns gives the same values (`test_reduced_problem_solves_like_the_whole_mesh`)
    and, on a dense mesh with one sample per 16 triangles, a system a third of the size.

    Parameters: unknowns U; triangle_unknowns (t, 3) int (-1: no value); triangle_areas (t,) float;
    sample_triangle (n,) int.
    Attributes: active (a,) int64, the touched unknowns (sorted); triangle_unknowns (t, 3) int64,
    renumbered over them (-1 for the others: their corners' areas still count towards the pull's
    lumped areas of the active corners of the same triangle); pattern, the SparsePattern of the
    sampled triangles over the a unknowns; lumped_areas (a,), the pull's areas (every triangle's).
    """

    def __init__(self, unknowns, triangle_unknowns, triangle_areas, sample_triangle):
        corners = np.asarray(triangle_unknowns, dtype=np.int64).reshape(-1, 3)
        sampled = np.zeros(corners.shape[0], dtype=bool)
        sampled[np.asarray(sample_triangle, dtype=np.int64)] = True
        touched = corners[sampled].ravel()
        self.active = np.unique(touched[touched >= 0])
        renumber = np.full(int(unknowns) + 1, -1, dtype=np.int64)          # index U: -1 stays -1
        renumber[self.active] = np.arange(self.active.shape[0])
        self.unknowns = int(unknowns)
        self.triangle_unknowns = renumber[np.where(corners >= 0, corners, self.unknowns)]
        self.pattern = SparsePattern(self.active.shape[0], np.where(sampled[:, None], self.triangle_unknowns, -1))
        valid = self.triangle_unknowns >= 0
        areas = np.repeat(np.asarray(triangle_areas, dtype=np.float64)[:, None] / 3.0, 3, axis=1)
        self.triangle_areas = np.asarray(triangle_areas, dtype=np.float64)
        self.lumped_areas = np.bincount(np.where(valid, self.triangle_unknowns, self.active.shape[0]).ravel(),
                                        weights=np.where(valid, areas, 0.0).ravel(),
                                        minlength=self.active.shape[0] + 1)[:-1]          # (a,)

    def system(self, sample_triangle, sample_barycentric, sample_weights, pull):
        """The LeastSquaresSystem over the active unknowns."""
        return LeastSquaresSystem(self.active.shape[0], self.triangle_unknowns, self.triangle_areas, sample_triangle,
                                  sample_barycentric, sample_weights, pull, pattern=self.pattern,
                                  lumped_areas=self.lumped_areas)

    def solve(self, system, sample_values, traced, tolerance=None, data_side=None):
        """(U, k) fitted values: the active unknowns solved from ``traced`` (U, k), the others ``traced``;
        and the CG iterations. data_side: optional system.data_side(sample_values), already computed."""
        traced = np.asarray(traced, dtype=np.float64)
        start = traced[self.active]
        options = {} if tolerance is None else {"tolerance": tolerance}
        x, iterations = conjugate_gradient(system, system.right_hand_side(sample_values, start, data_side),
                                           start=start, **options)
        out = traced.copy()
        out[self.active] = x
        return out, iterations


class LeastSquaresSystem:
    """The normal equations of one mesh's fit, assembled as a sparse matrix (rows sorted).

    Parameters
    ----------
    unknowns : int, U.
    triangle_unknowns : (t, 3) int, the unknown of each triangle corner, -1 for an
        element with no value (written as 0; held at 0 here).
    triangle_areas : (t,) float.
    sample_triangle : (n,) int, sample_barycentric : (n, 3) float, sample_weights : (n,) float.
    pull : float, beta.
    pattern : optional SparsePattern of (unknowns, triangle_unknowns), shared between systems; or of the
        triangles that hold samples only (the others' corners -1): a triangle without samples adds nothing
        to the matrix, so on a dense mesh with few samples the pattern is small. The pull's lumped areas
        always come from triangle_unknowns, every triangle.

    Attributes: rows, columns (m,) int64 and values (m,) float64, the matrix's non-zero
    entries sorted by row then column; pull_weights (U,) beta A_u (plus the floor); diagonal (U,).
    """

    def __init__(self, unknowns, triangle_unknowns, triangle_areas, sample_triangle, sample_barycentric,
                 sample_weights, pull, pattern=None, lumped_areas=None):
        self.pattern = pattern or SparsePattern(unknowns, triangle_unknowns)
        self.unknowns = self.pattern.unknowns
        corners = np.asarray(triangle_unknowns, dtype=np.int64).reshape(-1, 3)
        self.valid = corners >= 0                                    # (t, 3)
        self.corners = np.where(self.valid, corners, self.unknowns)  # -1 -> a padding unknown held at 0
        count = self.corners.shape[0]
        self.sample_triangle = np.asarray(sample_triangle, dtype=np.int64)
        self.sample_barycentric = np.asarray(sample_barycentric, dtype=np.float64)
        self.sample_weights = np.asarray(sample_weights, dtype=np.float64)
        b, w, t = self.sample_barycentric, self.sample_weights, self.sample_triangle
        pattern = self.pattern
        # G_t for the pattern's triangles only (on a dense mesh with few samples, a small share of them).
        local = np.full(count, -1, dtype=np.int64)
        local[pattern.triangles] = np.arange(pattern.triangles.shape[0])
        t_local = local[t]
        weighted = w[:, None] * b                                    # (n, 3) w_s b_s,i
        inside = t_local >= 0                                        # a sample on a triangle of no values adds 0
        if not inside.all():
            t_local, weighted, b = t_local[inside], weighted[inside], b[inside]
        blocks = np.empty((pattern.triangles.shape[0], 3, 3))        # G_t
        for i in range(3):
            for j in range(i, 3):
                blocks[:, i, j] = blocks[:, j, i] = np.bincount(t_local, weights=weighted[:, i] * b[:, j],
                                                                minlength=blocks.shape[0])
        if lumped_areas is None:
            areas = np.asarray(triangle_areas, dtype=np.float64)
            lumped_areas = self._scatter(np.repeat(areas[:, None] / 3.0, 3, axis=1))
        lumped = np.asarray(lumped_areas, dtype=np.float64)
        floor = PULL_FLOOR * (float(lumped.mean()) if self.unknowns else 0.0)
        self._lumped, self._floor = lumped, max(floor, 1e-300)
        # The samples' part B^T W B, without the pull: the same for every pull on these samples, so the held-out
        # choice assembles it once per fold (with_pull). bincount sums each entry's terms in order and the pull
        # comes last on the diagonal, so adding it afterwards gives the same bits as one bincount of both.
        kept = int(pattern.local_keep.sum())
        self._mass_values = np.bincount(pattern.inverse[:kept], weights=blocks.ravel()[pattern.local_keep],
                                        minlength=pattern.entries)                 # (m,)
        self.rows, self.columns = pattern.rows, pattern.columns
        self._table_columns = pattern.table_columns
        self._set_pull(pull)
        # The right-hand side's scatter: each sample's three corners.
        self._sample_unknowns = self.corners[t].ravel()                          # (n * 3,)
        self._sample_factors = w[:, None] * self.sample_barycentric               # (n, 3) w_s b_s,i

    def _set_pull(self, pull):
        """The pull-dependent attributes: pull_weights, values, diagonal and the product's tables."""
        pattern = self.pattern
        self.pull = float(pull)
        self.pull_weights = self.pull * self._lumped + self._floor              # (U,) beta A_u
        self.values = self._mass_values.copy()
        self.values[pattern.diagonal_entries] += self.pull_weights
        self.diagonal = self.values[pattern.diagonal_entries]
        self._table_values = np.zeros((self.unknowns, pattern.width))
        self._table_values[self.rows[pattern.in_table], pattern.table_position] = self.values[pattern.in_table]
        tail = ~pattern.in_table
        self._tail = (self.rows[tail], self.columns[tail], self.values[tail])

    def with_pull(self, pull):
        """The same samples' system with another pull beta: the samples' part is shared, not assembled again
        (the same bits as a LeastSquaresSystem built with that pull)."""
        other = copy.copy(self)
        other._set_pull(pull)
        return other

    def _scatter(self, per_corner):
        """(U,) sums of (t, 3) per-corner values into their unknowns (invalid corners dropped)."""
        return np.bincount(self.corners.ravel(), weights=np.where(self.valid, per_corner, 0.0).ravel(),
                           minlength=self.unknowns + 1)[:self.unknowns]

    def apply(self, x):
        """(U, k) A x for (U, k) x: a gather and a short fixed-order sum per row, all columns at once."""
        x = np.asarray(x, dtype=np.float64)
        out = np.empty_like(x)
        # In blocks of rows, so the gathered (rows, width, k) block stays in cache.
        for start in range(0, self.unknowns, APPLY_BLOCK_ROWS):
            stop = min(start + APPLY_BLOCK_ROWS, self.unknowns)
            np.einsum("uw,uwk->uk", self._table_values[start:stop], x[self._table_columns[start:stop]],
                      out=out[start:stop])
        rows, columns, values = self._tail
        if rows.size:
            for column in range(x.shape[1]):
                out[:, column] += np.bincount(rows, weights=values * x[columns, column], minlength=self.unknowns)
        return out

    def data_side(self, sample_values):
        """(U, k) B^T W f from sample values (n, k): the right-hand side's part that no pull changes."""
        f = np.asarray(sample_values, dtype=np.float64)
        out = np.empty((self.unknowns, f.shape[1]))
        for column in range(f.shape[1]):
            out[:, column] = np.bincount(self._sample_unknowns, weights=(self._sample_factors * f[:, column, None])
                                         .ravel(), minlength=self.unknowns + 1)[:self.unknowns]
        return out

    def right_hand_side(self, sample_values, vertex_values, data_side=None):
        """(U, k) B^T W f + beta Lambda f_v from sample values (n, k) and traced unknown values (U, k);
        data_side: optional (U, k) data_side(sample_values), already computed (the same bits)."""
        if data_side is None:
            data_side = self.data_side(sample_values)
        return self.pull_weights[:, None] * np.asarray(vertex_values, dtype=np.float64) + data_side

    def dense(self):
        """(U, U) the matrix, for tests on small meshes."""
        out = np.zeros((self.unknowns, self.unknowns))
        out[self.rows, self.columns] = self.values
        return out


class NotConverged(ArithmeticError):
    """The conjugate-gradient solve did not reach its tolerance."""


def conjugate_gradient(system, rhs, start=None, tolerance=CG_RELATIVE_RESIDUAL, max_iterations=CG_MAX_ITERATIONS):
    """Solve system.apply(x) = rhs (U, k) for every column at once; Jacobi-preconditioned CG.

    start : optional (U, k) first guess (the traced values: already close).
    Returns (x (U, k) float64, iterations int). Raises NotConverged.
    Each column has its own step lengths; a column that has converged stops moving.
    """
    b = np.asarray(rhs, dtype=np.float64)
    inverse_diagonal = 1.0 / system.diagonal[:, None]
    x = np.zeros_like(b) if start is None else np.array(start, dtype=np.float64)
    r = b - system.apply(x)
    z = r * inverse_diagonal
    p = z.copy()
    rz = np.sum(r * z, axis=0)
    goal = tolerance ** 2 * np.sum(b * b * inverse_diagonal, axis=0)
    for iteration in range(max_iterations + 1):
        active = rz > goal
        if not np.any(active):
            return x, iteration
        if iteration == max_iterations:
            break
        q = system.apply(p)
        pq = np.sum(p * q, axis=0)
        alpha = np.where(active & (pq > 0), rz / np.where(pq > 0, pq, 1.0), 0.0)
        x += alpha * p
        r -= alpha * q
        z = r * inverse_diagonal
        rz_next = np.sum(r * z, axis=0)
        beta = np.where(active, rz_next / np.where(rz > 0, rz, 1.0), 0.0)
        p = z + beta * p
        rz = rz_next
    raise NotConverged(f"the least-squares solve did not converge in {max_iterations} iterations")

"""Row-wise operations on (n, 3) arrays of vectors, component by component. No bpy use.

numpy's reductions over an axis of length 3 (np.linalg.norm(x, axis=1), np.sum(a * b,
axis=1), ndarray.max(axis=1)) and np.cross run a generic loop per row and make (n, 3)
temporaries: 3-5x slower than the same arithmetic on the three contiguous columns. These do
that arithmetic, in the same order ((x + y) + z, numpy's cross formula), so they give the
same bits as the numpy calls they replace (tests/core/test_vector_rows.py holds them equal),
and a bake that uses them bakes the bits it baked before.
"""

import numpy as np


def _columns(rows):
    rows = np.asarray(rows)
    return rows[:, 0], rows[:, 1], rows[:, 2]


def row_dots(a, b):
    """(n,): a_i . b_i for (n, 3) a and b, as np.sum(a * b, axis=1)."""
    ax, ay, az = _columns(a)
    bx, by, bz = _columns(b)
    total = ax * bx
    total += ay * by
    total += az * bz
    return total


def row_norms(rows):
    """(n,): |v_i| for (n, 3) rows, as np.linalg.norm(rows, axis=1)."""
    total = row_dots(rows, rows)
    return np.sqrt(total, out=total)


def row_max(rows):
    """(n,): the largest of each row's three values, as rows.max(axis=1) (NaN-propagating, as max)."""
    x, y, z = _columns(rows)
    return np.maximum(np.maximum(x, y), z)


def row_cross(a, b):
    """(n, 3): a_i x b_i, as np.cross(a, b) (its formula: a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0)."""
    a0, a1, a2 = _columns(a)
    b0, b1, b2 = _columns(b)
    out = np.empty((len(a0), 3), dtype=np.result_type(a0, b0))
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out

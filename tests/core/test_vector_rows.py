"""core/vector_rows.py gives the bits of the numpy calls it replaces, on values of every scale and sign."""

import numpy as np
import pytest

from shprt_addon.core.vector_rows import row_cross, row_dots, row_max, row_norms


@pytest.fixture
def rows():
    rng = np.random.default_rng(3)
    scales = 10.0 ** rng.uniform(-30, 30, size=(5000, 1))
    a = rng.normal(size=(5000, 3)) * scales
    b = rng.normal(size=(5000, 3)) * scales[::-1]
    a[:7] = [[0, 0, 0], [1, 0, 0], [-0.0, 0, 1], [1e-300, 1e-300, 1e-300], [1e200, 1e200, 1e200],
             [np.inf, 0, 0], [np.nan, 1, 1]]
    return a, b


def test_the_same_bits_as_numpy(rows):
    a, b = rows
    with np.errstate(all="ignore"):
        assert row_dots(a, b).tobytes() == np.sum(a * b, axis=1).tobytes()
        assert row_norms(a).tobytes() == np.linalg.norm(a, axis=1).tobytes()
        assert row_max(a).tobytes() == a.max(axis=1).tobytes()
        assert row_cross(a, b).tobytes() == np.cross(a, b).tobytes()
        f = a.astype(np.float32)
        assert row_cross(f, f[::-1]).tobytes() == np.cross(f, f[::-1]).tobytes()


def test_empty_rows():
    empty = np.zeros((0, 3))
    assert row_norms(empty).shape == (0,) and row_cross(empty, empty).shape == (0, 3)
    assert row_max(empty).shape == (0,)

"""The SH basis: the closed forms, the recurrence, orthonormality and the conventions."""

import math

import numpy as np
import pytest

from shprt_addon.core.bands import (MAX_BANDS, band_of_each_coeff, bands_from_n_coeffs,
                                    check_bands, n_coeffs, sh_band_of, sh_index)
from shprt_addon.core.sh.basis import evaluate_sh, normalise_directions, sh_basis
from shprt_addon.core.sh.legendre import sh_basis_by_recurrence
from shprt_addon.core.sh.quadrature import fibonacci_sphere, gauss_sphere_quadrature

#: float64 rounding of a handful of products: the closed forms and the recurrence
#: compute the same polynomials in different orders.
ROUNDING = 1e-13


def test_index_helpers_round_trip():
    """k = l(l+1) + m, and sh_band_of inverts it for every supported coefficient."""
    for k in range(n_coeffs(MAX_BANDS)):
        l, m = sh_band_of(k)
        assert sh_index(l, m) == k
    assert band_of_each_coeff(3) == [0, 1, 1, 1, 2, 2, 2, 2, 2]
    assert bands_from_n_coeffs(9) == 3


@pytest.mark.parametrize("bad", [0, 6, -1, 2.5, True])
def test_bands_out_of_range_is_refused(bad):
    with pytest.raises(ValueError, match="bands"):
        check_bands(bad)


def test_interface_constants():
    """The table of docs/INTERFACE.md, at a direction with no zero component."""
    x, y, z = normalise_directions([[0.3, -0.5, 0.7]])[0]
    expected = [0.282095, 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y,
                1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z,
                0.546274 * (x * x - y * y)]
    # docs/INTERFACE.md gives 6 significant digits.
    np.testing.assert_allclose(sh_basis([[x, y, z]], 3)[0], expected, rtol=2e-6)


@pytest.mark.parametrize("bands", [1, 2, 3])
def test_closed_forms_equal_recurrence(bands):
    dirs = normalise_directions(np.random.default_rng(0).normal(size=(500, 3)))
    np.testing.assert_allclose(sh_basis(dirs, bands), sh_basis_by_recurrence(dirs, bands),
                               atol=ROUNDING)


@pytest.mark.parametrize("bands", range(1, MAX_BANDS + 1))
def test_orthonormal_by_exact_quadrature(bands):
    """Gauss quadrature of degree 2(bands-1) integrates Y_i Y_j exactly."""
    dirs, weights = gauss_sphere_quadrature(2 * (bands - 1))
    basis = sh_basis(dirs, bands)
    gram = (basis * weights[:, None]).T @ basis
    np.testing.assert_allclose(gram, np.eye(bands * bands), atol=ROUNDING)


def test_recurrence_matches_textbook_band_4():
    """Y_4,0 = 3/16 sqrt(1/pi) (35 z^4 - 30 z^2 + 3), Y_4,4 = 3/16 sqrt(35/pi) (x^4 - 6x^2y^2 + y^4)."""
    x, y, z = normalise_directions([[0.2, 0.9, -0.4]])[0]
    b = sh_basis([[x, y, z]], 5)[0]
    assert b[sh_index(4, 0)] == pytest.approx(3 / 16 * math.sqrt(1 / math.pi) * (35 * z**4 - 30 * z**2 + 3), abs=ROUNDING)
    assert b[sh_index(4, 4)] == pytest.approx(3 / 16 * math.sqrt(35 / math.pi) * (x**4 - 6 * x * x * y * y + y**4), abs=ROUNDING)


def test_poles_and_axes_are_finite_and_exact():
    """At the poles the m != 0 terms vanish; on the axes the values are the constants."""
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    for bands in range(1, MAX_BANDS + 1):
        b = sh_basis(axes, bands)
        assert np.all(np.isfinite(b))
        for pole in (4, 5):
            for l in range(bands):
                for m in range(-l, l + 1):
                    if m != 0:
                        assert b[pole, sh_index(l, m)] == 0.0
    assert sh_basis(axes[:1], 2)[0, 3] == pytest.approx(math.sqrt(3 / (4 * math.pi)), abs=ROUNDING)


def test_normalise_handles_denormal_and_long_directions():
    d = np.array([[5e-320, 0, 0], [0, 1e300, 1e300], [3, 4, 0]])
    u = normalise_directions(d)
    np.testing.assert_allclose(u, [[1, 0, 0], [0, 2**-0.5, 2**-0.5], [0.6, 0.8, 0]], atol=1e-15)


@pytest.mark.parametrize("bad", [[[0, 0, 0]], [[np.nan, 0, 1]], [[np.inf, 0, 0]]])
def test_normalise_refuses_meaningless_directions(bad):
    with pytest.raises(ValueError, match="direction"):
        normalise_directions(bad)


def test_float32_agrees_with_float64():
    """float32 evaluation keeps about 7 digits (values are O(1))."""
    dirs = fibonacci_sphere(1000)
    np.testing.assert_allclose(sh_basis(dirs, 3, np.float32), sh_basis(dirs, 3), atol=1e-6)


def test_evaluate_sh_of_projected_delta_is_its_kernel():
    """The SH of the basis at d0 evaluated at d0 is sum_k Y_k(d0)^2 = bands^2 / (4 pi)."""
    d0 = normalise_directions([[1, 2, 3]])
    for bands in range(1, MAX_BANDS + 1):
        c = sh_basis(d0, bands)[0]
        assert evaluate_sh(c, d0)[0] == pytest.approx(bands**2 / (4 * math.pi), rel=1e-12)


def test_basis_in_chunks_is_the_same_bits_at_any_length():
    """sh_basis works in chunks of BASIS_CHUNK directions: every row must be the same bits whatever
    its place and the array's length (across chunk boundaries, a short last chunk, one direction)."""
    from shprt_addon.core.sh.basis import BASIS_CHUNK, normalise_directions, sh_basis
    rng = np.random.default_rng(21)
    d = normalise_directions(rng.normal(size=(2 * BASIS_CHUNK + 123, 3)))
    whole = sh_basis(d, 3)
    assert whole.shape == (d.shape[0], 9) and whole.flags.c_contiguous
    for start, stop in ((0, 1), (BASIS_CHUNK - 5, BASIS_CHUNK + 5), (BASIS_CHUNK + 1, d.shape[0])):
        np.testing.assert_array_equal(sh_basis(d[start:stop], 3), whole[start:stop])
    np.testing.assert_array_equal(np.concatenate([sh_basis(d[i:i + 1], 3) for i in range(0, d.shape[0], 997)]),
                                  whole[::997])
    assert sh_basis(np.zeros((0, 3)), 3).shape == (0, 9)

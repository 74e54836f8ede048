"""Rotation of SH expansions by an arbitrary 3x3 rotation, every band count. No bpy use.

Each band l is a (2l+1)-dimensional space that rotations map to itself, so the
rotation of band l is the (2l+1)^2 matrix M_l with Y_l(R^T d) = M_l^T Y_l(d) for
every direction d. :func:`sh_rotation_matrix` solves that from a fixed, well-spread
set of directions by least squares (exact up to rounding: both sides are in the
band's space); reference/sh_rotation_reference.py computes the same matrix as the
integrals M_ij = integral of Y_i(w) Y_j(R^T w) dw, the slow, obvious reference.

Meaning: if c are the coefficients of f, then M c are the coefficients of
g(w) = f(R^T w), the function turned by R (a feature of f at d moves to R d).
"""

import numpy as np

from ..bands import bands_from_n_coeffs, check_bands
from .basis import sh_basis
from .quadrature import fibonacci_sphere

#: Directions used to fit each band's rotation: 4 x the 25 coefficients of 5
#: bands keeps the least-squares system well conditioned (condition number < 3).
_FIT_DIRECTIONS = fibonacci_sphere(100)


def check_rotation(rotation):
    """(3, 3) float64 proper rotation matrix, or ValueError."""
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"a rotation must be a finite 3x3 matrix, got shape {r.shape}")
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise ValueError("the matrix is not a proper rotation (orthonormal with determinant +1)")
    return r


def sh_rotation_matrix(rotation, bands):
    """(bands**2, bands**2) float64 block-diagonal matrix that rotates SH coefficients by R."""
    bands = check_bands(bands)
    r = check_rotation(rotation)
    d = _FIT_DIRECTIONS
    original = sh_basis(d, bands)
    turned = sh_basis(d @ r, bands)       # row i is Y(R^T d_i)
    out = np.zeros((bands * bands, bands * bands))
    for l in range(bands):
        s = slice(l * l, (l + 1) ** 2)
        # original[:, s] @ M_l = turned[:, s]: Y_l(R^T d) = M_l^T Y_l(d) at every fit direction
        x, *_ = np.linalg.lstsq(original[:, s], turned[:, s], rcond=None)
        out[s, s] = x
    return out


def rotate_sh(coefficients, rotation):
    """Rotate SH coefficients by R.

    Parameters
    ----------
    coefficients : (bands**2,) or (bands**2, c) float, or (n, bands**2, c) for n vertices.
    rotation : (3, 3) rotation matrix.
    Returns
    -------
    float64 array of the same shape: the coefficients of f(R^T w).
    """
    c = np.asarray(coefficients, dtype=np.float64)
    axis = 1 if c.ndim == 3 else 0
    m = sh_rotation_matrix(rotation, bands_from_n_coeffs(c.shape[axis]))
    return np.moveaxis(np.tensordot(m, c, axes=([1], [axis])), 0, axis)

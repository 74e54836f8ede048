"""Real SH basis evaluation at directions (the fast path). No bpy use.

Closed forms for bands <= 3 (the constants of docs/INTERFACE.md, each with its closed
form), falling back to the Legendre recurrence of :mod:`sh_legendre` above that.
The tests hold the two together.
"""

import math

import numpy as np

from ..bands import bands_from_n_coeffs, check_bands
from .legendre import sh_basis_by_recurrence

Y00 = 0.5 / math.sqrt(math.pi)              # 0.282095  = 1/(2 sqrt(pi))
Y1 = math.sqrt(3.0 / (4.0 * math.pi))       # 0.488603  = sqrt(3/(4 pi)) * (y, z, x)
Y2_XY = math.sqrt(15.0 / (4.0 * math.pi))   # 1.092548  = sqrt(15/(4 pi)) * (xy, yz, xz)
Y20 = math.sqrt(5.0 / (16.0 * math.pi))     # 0.315392  = sqrt(5/(16 pi)) * (3 z^2 - 1)
Y22 = math.sqrt(15.0 / (16.0 * math.pi))    # 0.546274  = sqrt(15/(16 pi)) * (x^2 - y^2)

def normalise_directions(directions, dtype=np.float64):
    """Unit vectors from (n, 3) directions of any non-zero finite length.

    Denormal inputs are rescaled before normalising so that their squares do not
    underflow to zero. Raises ValueError for zero, NaN or Inf directions.
    Returns (n, 3) array of ``dtype``.
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(d)):
        raise ValueError("directions contain NaN or Inf")
    biggest = np.max(np.abs(d), axis=1, keepdims=True)
    if np.any(biggest == 0):
        raise ValueError("directions contain a zero vector, which has no direction")
    scaled = d / np.where(biggest > 0, biggest, 1.0)   # now max |component| == 1
    return (scaled / np.linalg.norm(scaled, axis=1, keepdims=True)).astype(dtype, copy=False)


def sh_basis(directions, bands, dtype=np.float64):
    """Real orthonormal SH basis at unit directions.

    Parameters
    ----------
    directions : (n, 3) float, unit vectors in Blender's frame (Z up). Not normalised
        here: call :func:`normalise_directions` first when unsure.
    bands : int, 1..MAX_BANDS.
    dtype : float32 or float64, the dtype of the arithmetic and the result.
    Returns
    -------
    (n, bands**2) array of ``dtype``, column k = l(l+1) + m.
    """
    bands = check_bands(bands)
    d = np.asarray(directions, dtype=dtype).reshape(-1, 3)
    if bands > 3:
        return sh_basis_by_recurrence(d, bands).astype(dtype, copy=False)
    # Each coefficient is computed as one contiguous row from contiguous x, y, z (the
    # components of (n, 3) are strided), then the rows are transposed into the output: 2.5x
    # faster at 350k directions (the bake's rotation to world space), the same operations in
    # the same order, so the same bits. In chunks of BASIS_CHUNK directions, so that the rows
    # are still in cache when they are transposed (2.9x at 90k directions against one chunk).
    out = np.empty((d.shape[0], bands * bands), dtype=dtype)
    rows = np.empty((bands * bands, min(d.shape[0], BASIS_CHUNK)), dtype=dtype)
    for start in range(0, d.shape[0], BASIS_CHUNK):
        part = d[start:start + BASIS_CHUNK]
        chunk = rows[:, :part.shape[0]]
        _closed_form_rows(part, bands, chunk)
        out[start:start + part.shape[0]] = chunk.T
    return out


#: Directions per chunk of sh_basis: 9 rows of 4096 float64 (288 kB) stay in the core's cache.
BASIS_CHUNK = 4096


def _closed_form_rows(d, bands, rows):
    """Fill rows (bands**2, n) with the closed-form basis (bands <= 3) at unit directions d (n, 3)."""
    x, y, z = (np.ascontiguousarray(d[:, j]) for j in range(3))
    rows[0] = Y00
    if bands >= 2:
        np.multiply(Y1, y, out=rows[1])
        np.multiply(Y1, z, out=rows[2])
        np.multiply(Y1, x, out=rows[3])
    if bands >= 3:
        for k, (a, b) in ((4, (x, y)), (5, (y, z)), (7, (x, z))):
            np.multiply(Y2_XY, a, out=rows[k])                # Y2_XY * a * b
            rows[k] *= b
        np.multiply(3.0, z, out=rows[6])                      # Y20 * (3 z z - 1)
        rows[6] *= z
        rows[6] -= 1.0
        rows[6] *= Y20
        np.multiply(x, x, out=rows[8])                        # Y22 * (x x - y y)
        rows[8] -= y * y
        rows[8] *= Y22


def evaluate_sh(coefficients, directions):
    """Value of an SH expansion at unit directions.

    Parameters
    ----------
    coefficients : (bands**2,) or (bands**2, c) float, e.g. c = 3 for RGB.
    directions : (n, 3) unit vectors.
    Returns
    -------
    (n,) or (n, c) float64.
    """
    coefficients = np.asarray(coefficients, dtype=np.float64)
    bands = bands_from_n_coeffs(coefficients.shape[0])
    return sh_basis(directions, bands) @ coefficients

"""Projection of environment images to SH light coefficients. No bpy use.

light L_k = integral of L(w) Y_k(w) dw (docs/INTERFACE.md): radiance, not pre-convolved.

Equirect images take the fast, exact path :func:`project_equirect`: the image is
read as piecewise constant over its texels (each texel a patch of the sphere, as
Ramamoorthi and Hanrahan 2001 and Ko & Ko weight a texel by its solid angle), and
the basis is integrated exactly over each texel instead of sampled at its centre.
On an equirect map the real SH basis separates,

    Y_lm(e, phi) = c_lm Ptilde_l^|m|(sin e) cos^|m|(e) trig_m(phi),

so the texel integral is a row factor (integral over [e0, e1] of
Ptilde cos^(|m|+1) de, by Gauss-Legendre) times a column factor (integral of
trig_m over [phi0, phi1], in closed form), and the projection is one matrix product
per block of rows. The l = 0 case is the exact solid angle. A 1x1 image is then
projected exactly to a constant, and no texel-centre aliasing enters at all.

Memory stays bounded: rows go through in blocks of about ``BLOCK_TEXELS`` texels,
converted to float64 one block at a time; sums are float64.

:func:`project_samples` is the generic path (weighted directions), used for the
mirror ball and by the slow reference in the tests.
"""

import math

import numpy as np

from ..bands import check_bands, sh_index
from ..sh.basis import sh_basis
from ..sh.legendre import legendre_without_sine, sh_normalisation
from .equirect import equirect_column_azimuth_edges, equirect_row_elevation_edges

#: Texels per block of rows: 256k texels are 6 MB as float64 RGB, so an 8k x 4k map
#: goes through in 128 blocks with little memory beyond the image itself, and each
#: block is still one large matrix product.
BLOCK_TEXELS = 1 << 18

#: Gauss-Legendre nodes per row for the row integrals. The integrand is a
#: trigonometric polynomial of degree <= bands + 1 in the elevation; 16 nodes
#: integrate it to rounding error even over a single row spanning pi (a 1-row image).
ROW_QUADRATURE_NODES = 16


class ImageDataError(ValueError):
    """The image's texels cannot be projected (NaN or Inf, wrong shape)."""


class ProjectionResult:
    """Light coefficients and what was repaired on the way.

    Attributes
    ----------
    coefficients : (bands**2, 3) float64, RGB light coefficients, Blender frame.
    negative_texels : int, texel channels below zero that were clamped to zero.
    """

    def __init__(self, coefficients, negative_texels):
        self.coefficients = coefficients
        self.negative_texels = negative_texels


def equirect_column_factors(width, bands):
    """(2*bands - 1, width) float64: integral of trig_m(phi) over each column's azimuths.

    Row j of the result is m = j - (bands - 1): sin(|m| phi) for m < 0, 1 for m = 0,
    cos(m phi) for m > 0.
    """
    edges = equirect_column_azimuth_edges(width)
    hi, lo = edges[:-1], edges[1:]       # phi decreases with the column index
    out = np.empty((2 * bands - 1, width), dtype=np.float64)
    for j, m in enumerate(range(-(bands - 1), bands)):
        if m == 0:
            out[j] = hi - lo
        elif m > 0:
            out[j] = (np.sin(m * hi) - np.sin(m * lo)) / m
        else:
            a = -m
            out[j] = (np.cos(a * lo) - np.cos(a * hi)) / a
    return out


def equirect_row_factors(height, bands):
    """(bands**2, height) float64: c_lm times the integral over each row of Ptilde cos^(|m|+1).

    Multiplied by the column factor of m, this is the exact integral of Y_lm over a texel.
    """
    edges = equirect_row_elevation_edges(height)
    nodes, weights = np.polynomial.legendre.leggauss(ROW_QUADRATURE_NODES)
    half = 0.5 * np.diff(edges)[:, None]
    elevations = (0.5 * (edges[:-1] + edges[1:]))[:, None] + half * nodes[None, :]
    sin_e, cos_e = np.sin(elevations).ravel(), np.cos(elevations).ravel()
    legendre = legendre_without_sine(sin_e, bands)
    out = np.empty((bands * bands, height), dtype=np.float64)
    for l in range(bands):
        for m in range(-l, l + 1):
            a = abs(m)
            c_lm = sh_normalisation(l, a) * (math.sqrt(2.0) if m != 0 else 1.0)
            integrand = (legendre[(l, a)] * cos_e ** (a + 1)).reshape(height, -1)
            out[sh_index(l, m)] = c_lm * (integrand @ weights) * half[:, 0]
    return out


def _load_block(block, out, first_row, name, clamp_negative):
    """Copy an image block into ``out`` (rows, 3, width) float64; return the negatives counted.

    NaN and Inf are refused with the image's name; negative channels are counted and,
    when ``clamp_negative``, set to zero in place. No temporary larger than ``out``/8.
    """
    rgb = block[..., :3] if block.shape[-1] >= 3 else np.repeat(block, 3, axis=-1)
    np.copyto(out, rgb.transpose(0, 2, 1))
    if not np.isfinite(out).all():
        bad = ~np.isfinite(out)
        raise ImageDataError(f"{name}: {int(np.count_nonzero(bad))} texel channel(s) are NaN or Inf "
                             f"(first in row {first_row + int(np.argwhere(bad)[0][0])})")
    count = int(np.count_nonzero(out < 0.0))
    if count and clamp_negative:
        np.maximum(out, 0.0, out=out)
    return count


def check_image_shape(pixels, name="image"):
    """Return ``pixels`` as an (h, w, c) array, c in (1, 3, 4), or raise ImageDataError."""
    pixels = np.asarray(pixels)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    if pixels.ndim != 3 or pixels.shape[2] not in (1, 3, 4):
        raise ImageDataError(f"{name}: expected (height, width, 1|3|4) pixels, got shape {pixels.shape}")
    if pixels.shape[0] < 1 or pixels.shape[1] < 1:
        raise ImageDataError(f"{name}: image has no texels (shape {pixels.shape})")
    return pixels


def project_equirect(pixels, bands, name="image", clamp_negative=True):
    """Project an equirect image to SH, integrating the basis exactly over each texel.

    Parameters
    ----------
    pixels : (height, width, c) float32 or float64, c = 1, 3 or 4 (alpha ignored),
        linear radiance, row 0 at the bottom (Blender's order).
    bands : int, 1..MAX_BANDS.
    name : str, used in error messages (the image's name or file).
    clamp_negative : bool, clamp negative radiance to zero (the default; counted in
        the result either way). False keeps signed test environments signed.
    Returns
    -------
    ProjectionResult with coefficients (bands**2, 3) float64.
    Raises ImageDataError for NaN/Inf texels or a bad shape; negative texel channels
    are clamped to zero and counted (lossy HDR codecs leave tiny negatives near 0).
    """
    bands = check_bands(bands)
    pixels = check_image_shape(pixels, name)
    height, width = pixels.shape[:2]
    column_factors = equirect_column_factors(width, bands).T           # (width, 2B-1)
    row_factors = equirect_row_factors(height, bands)                   # (B^2, height)
    m_column = np.array([bands - 1 + m for l in range(bands) for m in range(-l, l + 1)])
    per_row = np.empty((height, 2 * bands - 1, 3), dtype=np.float64)   # (rows, m, rgb)
    rows_per_block = max(1, BLOCK_TEXELS // width)
    negatives = 0
    buffer = np.empty((rows_per_block, 3, width), dtype=np.float64)
    for start in range(0, height, rows_per_block):
        stop = min(height, start + rows_per_block)
        rows = buffer[:stop - start]
        negatives += _load_block(pixels[start:stop], rows, start, name, clamp_negative)
        # (rows * 3, width) @ (width, 2B-1): one BLAS call per block.
        products = rows.reshape(-1, width) @ column_factors
        per_row[start:stop] = products.reshape(stop - start, 3, -1).transpose(0, 2, 1)
    coefficients = np.einsum("kr,krc->kc", row_factors, per_row[:, m_column, :].transpose(1, 0, 2))
    return ProjectionResult(coefficients, negatives)


def project_samples(values, directions, solid_angles, bands):
    """Project sampled radiance to SH: sum of value * Y(direction) * solid angle.

    Parameters
    ----------
    values : (n, c) float, radiance per sample.
    directions : (n, 3) float, unit directions.
    solid_angles : (n,) float, the measure each sample stands for (summing to 4 pi
        for a full sphere).
    Returns
    -------
    (bands**2, c) float64.
    """
    values = np.asarray(values, dtype=np.float64)
    weights = np.asarray(solid_angles, dtype=np.float64).reshape(-1, 1)
    basis = sh_basis(np.asarray(directions, dtype=np.float64).reshape(-1, 3), bands)
    return basis.T @ (values.reshape(basis.shape[0], -1) * weights)

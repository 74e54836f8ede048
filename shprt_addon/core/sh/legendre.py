"""Real SH basis for any band count by the associated Legendre recurrence. No bpy use.

This is the general (and slow, obvious) evaluation that :mod:`sh_basis` uses above
3 bands and that the tests hold the closed forms against.

Convention (docs/INTERFACE.md): real, orthonormal, no Condon-Shortley
phase (Sloan 2008, "Stupid Spherical Harmonics Tricks"; Ramamoorthi and Hanrahan 2001):

    Y_lm = sqrt(2) K_lm P_l^m(cos theta) cos(m phi)      m > 0
    Y_l0 = K_l0 P_l^0(cos theta)
    Y_lm = sqrt(2) K_l|m| P_l^|m|(cos theta) sin(|m| phi)  m < 0
    K_lm = sqrt((2l+1) / (4 pi) * (l-m)! / (l+m)!)

To stay finite and exact at the poles, P_l^m is carried without its sin^m(theta)
factor, and sin^m(theta) cos(m phi), sin^m(theta) sin(m phi) are taken as the real and
imaginary parts of (x + i y)^m; no atan2 is needed.
"""

import math

import numpy as np

from ..bands import check_bands, sh_index


def sh_normalisation(l, m):
    """K_lm = sqrt((2l+1)/(4 pi) (l-|m|)!/(l+|m|)!) for the orthonormal real basis."""
    m = abs(m)
    return math.sqrt((2 * l + 1) / (4 * math.pi) * math.factorial(l - m) / math.factorial(l + m))


def legendre_without_sine(zs, bands):
    """P_l^m(z) / sin^m(theta) for 0 <= m <= l < bands, without Condon-Shortley phase.

    Parameters
    ----------
    zs : (n,) float64, cos(theta) of unit directions.
    Returns
    -------
    dict mapping (l, m) to an (n,) float64 array.

    Recurrences (Press et al., Numerical Recipes 6.7, with the phase and the sine
    power removed): P_m^m = (2m-1)!!; P_{m+1}^m = z (2m+1) P_m^m;
    (l-m) P_l^m = (2l-1) z P_{l-1}^m - (l+m-1) P_{l-2}^m.
    """
    values = {}
    for m in range(bands):
        double_factorial = float(np.prod(np.arange(2 * m - 1, 0, -2))) if m > 0 else 1.0
        values[(m, m)] = np.full_like(zs, double_factorial)
        if m + 1 < bands:
            values[(m + 1, m)] = zs * (2 * m + 1) * values[(m, m)]
        for l in range(m + 2, bands):
            values[(l, m)] = ((2 * l - 1) * zs * values[(l - 1, m)]
                              - (l + m - 1) * values[(l - 2, m)]) / (l - m)
    return values


def sh_basis_by_recurrence(directions, bands):
    """Real SH basis at unit directions, any band count, by recurrence.

    Parameters
    ----------
    directions : (n, 3) float, unit vectors (x, y, z) in Blender's frame (Z up).
    bands : int.
    Returns
    -------
    (n, bands**2) float64, column k = sh_index(l, m).
    """
    bands = check_bands(bands)
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    legendre = legendre_without_sine(z, bands)
    out = np.empty((d.shape[0], bands * bands), dtype=np.float64)
    # (x + i y)^m = sin^m(theta) (cos m phi + i sin m phi), built by repeated products.
    cos_part, sin_part = np.ones_like(x), np.zeros_like(x)
    for m in range(bands):
        for l in range(m, bands):
            k_lm = sh_normalisation(l, m)
            if m == 0:
                out[:, sh_index(l, 0)] = k_lm * legendre[(l, 0)]
            else:
                scaled = math.sqrt(2.0) * k_lm * legendre[(l, m)]
                out[:, sh_index(l, m)] = scaled * cos_part
                out[:, sh_index(l, -m)] = scaled * sin_part
        cos_part, sin_part = cos_part * x - sin_part * y, cos_part * y + sin_part * x
    return out

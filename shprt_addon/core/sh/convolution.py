"""Irradiance convolution, deringing windows and the light's range check. No bpy use.

Irradiance E(n) = integral of L(w) max(0, n.w) dw = sum_lm A_l L_lm Y_lm(n)
(Ramamoorthi and Hanrahan 2001, "An Efficient Representation for Irradiance
Environment Maps", eq. 8-9): A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4, A_l = 0 for odd
l > 1, and for even l >= 2

    A_l = 2 pi (-1)^(l/2 - 1) / ((l + 2)(l - 1)) * l! / (2^l ((l/2)!)^2).

Truncating a light with a bright, small source to a few bands rings: the
reconstructed irradiance can go negative on the side facing away from the sun.
A window sigma_l applied per band trades that ringing for contrast (Sloan 2008,
"Stupid Spherical Harmonics (SH) Tricks", section on windowing).
:func:`irradiance_range` reports the minimum and maximum of E over the sphere so that
a user sees both.
"""

import math

import numpy as np

from ..bands import band_of_each_coeff, bands_from_n_coeffs, check_bands
from ..codec.metrics import negative_irradiance_share
from ..colour import luminance
from .basis import sh_basis
from .quadrature import fibonacci_sphere

#: The fixed windows (:func:`window_factors`). The automatic window is a Hanning window
#: whose width :func:`widest_nonnegative_width` finds for a given bake.
WINDOWS = ("none", "hanning", "lanczos")
AUTO_WINDOW = "auto"
#: The window the command line applies unless told otherwise, chosen from measurements
#: (benchmarks/choose_window.py, docs/NOTES-window.md): of the four, only 'auto' leaves no
#: baked vertex with negative irradiance on every scene and light measured, and where a
#: fixed window also does, 'auto' (the widest such) has the lower error against Cycles.
DEFAULT_WINDOW = "auto"
#: The shape the automatic window widens or narrows.
AUTO_WINDOW_SHAPE = "hanning"
#: Bisection steps of the automatic window's width: each halves the interval of widths
#: in which the last non-negative one lies; 30 steps pin it far finer than it matters.
AUTO_WINDOW_STEPS = 30
#: The widest width the automatic window tries, in multiples of bands: at 8 x bands a
#: Hanning window keeps more than 95% of the last band, so wider is "none" for any purpose.
AUTO_WINDOW_MAX_WIDTH_PER_BAND = 8.0

#: Directions at which :func:`irradiance_range` looks for the extremes: 4096
#: Fibonacci points are 3.2 degrees apart, far finer than the narrowest lobe of 5
#: bands, so the sampled minimum is within 0.2% of the true one.
RANGE_DIRECTIONS = 4096


def clamped_cosine_band_factor(l):
    """A_l, the SH coefficient of max(0, cos theta) divided by sqrt(4 pi / (2l+1))."""
    if l < 0:
        raise ValueError(f"band l must be >= 0, got {l}")
    if l == 0:
        return math.pi
    if l == 1:
        return 2.0 * math.pi / 3.0
    if l % 2 == 1:
        return 0.0
    half = l // 2
    return (2.0 * math.pi * (-1.0) ** (half - 1) / ((l + 2) * (l - 1))
            * math.factorial(l) / (2.0 ** l * math.factorial(half) ** 2))


def clamped_cosine_factors(bands):
    """(bands**2,) float64: A_l repeated over each band's coefficients."""
    return np.array([clamped_cosine_band_factor(l) for l in band_of_each_coeff(bands)])


def clamped_cosine_coefficients(normals, bands):
    """(n, bands**2) float64: SH projection of max(0, n.w) for unit normals n.

    This is the transfer of an unoccluded surface point: T_k = A_l Y_k(n).
    """
    return sh_basis(normals, bands) * clamped_cosine_factors(bands)[None, :]


def window_factors(bands, window="none", width=None):
    """(bands**2,) float64 deringing factors sigma_l per coefficient.

    window : 'none', 'hanning' (sigma_l = (1 + cos(pi l / w)) / 2) or 'lanczos'
        (sigma_l = sin(pi l / w) / (pi l / w)), zero for l >= w.
    width : w, default bands + 1, so that the last band is damped but kept.
    """
    bands = check_bands(bands)
    if window not in WINDOWS:
        raise ValueError(f"window must be one of {', '.join(WINDOWS)}, got {window!r}")
    w = float(bands + 1 if width is None else width)
    if w <= 0:
        raise ValueError(f"window width must be > 0, got {width}")
    per_band = []
    for l in range(bands):
        x = l / w
        if window == "none":
            per_band.append(1.0)
        elif x >= 1.0:
            per_band.append(0.0)
        elif window == "hanning":
            per_band.append(0.5 * (1.0 + math.cos(math.pi * x)))
        else:
            per_band.append(1.0 if l == 0 else math.sin(math.pi * x) / (math.pi * x))
    return np.array([per_band[l] for l in band_of_each_coeff(bands)])


def apply_window(coefficients, window="none", width=None):
    """Coefficients (bands**2, ...) multiplied per band by :func:`window_factors`."""
    c = np.asarray(coefficients, dtype=np.float64)
    sigma = window_factors(bands_from_n_coeffs(c.shape[0]), window, width)
    return c * sigma.reshape((-1,) + (1,) * (c.ndim - 1))


def irradiance(light, normals):
    """E(n) = sum_k A_l L_k Y_k(n) for an unoccluded surface.

    light : (bands**2, c) float. normals : (n, 3) unit vectors. Returns (n, c) float64.
    """
    light = np.asarray(light, dtype=np.float64)
    return clamped_cosine_coefficients(normals, bands_from_n_coeffs(light.shape[0])) @ light


def irradiance_range(light, window="none", width=None):
    """Where and how far the light's reconstructed irradiance goes, over the sphere.

    light : (bands**2, 3) float64 RGB coefficients.
    Returns a dict: ``min`` and ``max`` (3,) per channel, ``min_luminance``,
    ``max_luminance``, ``min_direction`` (3,) where the luminance is lowest,
    ``negative`` (True when some channel goes below zero) and ``contrast``, the
    luminance (max - min) / (max + min), to show what a window costs.
    """
    windowed = apply_window(light, window, width)
    dirs = fibonacci_sphere(RANGE_DIRECTIONS)
    e = irradiance(windowed, dirs)
    lum = luminance(e)
    low, high = float(lum.min()), float(lum.max())
    return {
        "window": window,
        "min": e.min(axis=0).tolist(),
        "max": e.max(axis=0).tolist(),
        "min_luminance": low,
        "max_luminance": high,
        "min_direction": dirs[int(np.argmin(lum))].tolist(),
        "negative": bool(np.any(e.min(axis=0) < 0.0)),
        "contrast": (high - low) / (high + low) if high + low != 0 else 0.0,
    }


def widest_nonnegative_width(transfers, light, shape=AUTO_WINDOW_SHAPE, steps=AUTO_WINDOW_STEPS):
    """The widest width w of window ``shape`` whose windowed light gives no point negative irradiance.

    transfers : (n, k) float, the baked (shadowed) transfer vectors, k <= rows of light.
    light : (k', 3) float, the unwindowed light.
    Returns None when the unwindowed light already shades every point non-negatively
    (no window needed), else w > 0 for :func:`apply_window` (``width=w``).

    Like Filament's cmgen ``--sh-window auto``, which bisects its window's cutoff until
    the environment's reconstructed irradiance is non-negative; but tested over the
    baked transfers: E = T . L at a shadowed point integrates the band-limited
    *radiance* over the visible directions only, and that rings where the unoccluded
    irradiance (a clamped-cosine average) does not. Width 1 keeps only the DC term,
    E = T_0 L_0 >= 0 for any non-negative light wherever T_0 >= 0, so a non-negative width
    always exists; a point negative even at width 1 (T_0 < 0: a fitted or noisy transfer,
    not ringing) no window can help, and it is left out of the search rather than
    shrinking every point's light to its DC term. The bisection assumes negativity grows
    with width (true in every measured case, docs/NOTES-window.md) and returns the narrow
    end of its last interval.
    """
    t = np.asarray(transfers, dtype=np.float64)
    c = np.asarray(light, dtype=np.float64)
    bands = bands_from_n_coeffs(t.shape[1])
    c = c[:t.shape[1]]
    t = t[~np.any(t @ apply_window(c, shape, 1.0) < 0.0, axis=1)]

    def negative(width):
        return negative_irradiance_share(t, apply_window(c, shape, width)) > 0.0

    if not negative_irradiance_share(t, c) > 0.0:
        return None
    low, high = 1.0, AUTO_WINDOW_MAX_WIDTH_PER_BAND * bands
    if not negative(high):
        return high
    for _ in range(steps):
        middle = 0.5 * (low + high)
        if negative(middle):
            high = middle
        else:
            low = middle
    return low


def unoccluded_nonnegative_width(light, shape=AUTO_WINDOW_SHAPE):
    """:func:`widest_nonnegative_width` over unoccluded surfaces facing every direction: the
    window that keeps the light's irradiance (not a bake's) non-negative over the sphere, as
    Filament's cmgen ``--sh-window auto`` does. For ``project-env``, which has no bake."""
    c = np.asarray(light, dtype=np.float64)
    normals = fibonacci_sphere(RANGE_DIRECTIONS)
    return widest_nonnegative_width(clamped_cosine_coefficients(normals, bands_from_n_coeffs(c.shape[0])), c, shape)

"""The SH vocabulary, defined once. No bpy use.

"bands" is what Ko & Ko (2008) call "order" and what some papers call
"degree + 1": bands = 3 means l = 0, 1, 2, which is 9 coefficients. The number of
coefficients is ``bands**2`` and coefficient k of band l and index m (-l <= m <= l)
is ``k = l*(l+1) + m`` (as google/spherical-harmonics' GetIndex). Everything else in
shprt says "bands" and calls :func:`n_coeffs` and :func:`sh_index`.
"""

MIN_BANDS = 1
#: Largest band count the float path supports; the closed-form basis covers <= 3,
#: the Legendre recurrence covers the rest (see sh_basis.py).
MAX_BANDS = 5


def n_coeffs(bands):
    """Number of SH coefficients for ``bands`` bands: bands**2."""
    return check_bands(bands) ** 2


def sh_index(l, m):
    """Coefficient index k of band l, index m (|m| <= l): k = l(l+1) + m."""
    if not (l >= 0 and -l <= m <= l):
        raise ValueError(f"SH index needs l >= 0 and |m| <= l, got l={l}, m={m}")
    return l * (l + 1) + m


def sh_band_of(k):
    """Band l and index m of coefficient k (the inverse of :func:`sh_index`)."""
    if k < 0:
        raise ValueError(f"SH coefficient index must be >= 0, got {k}")
    l = int(k ** 0.5)
    while (l + 1) ** 2 <= k:  # guard against rounding of the square root
        l += 1
    while l * l > k:
        l -= 1
    return l, k - l * (l + 1)


def band_of_each_coeff(bands):
    """List of length bands**2: the band l of each coefficient index k."""
    return [l for l in range(check_bands(bands)) for _ in range(2 * l + 1)]


def bands_from_n_coeffs(count):
    """Band count whose bands**2 equals ``count``; ValueError if it is not a square."""
    bands = int(round(count ** 0.5))
    if bands * bands != count:
        raise ValueError(f"{count} SH coefficients is not a square number of coefficients")
    return check_bands(bands)


def check_bands(bands):
    """Return ``bands`` as an int, or raise ValueError naming the setting."""
    if isinstance(bands, bool) or int(bands) != bands:
        raise ValueError(f"bands must be a whole number, got {bands!r}")
    bands = int(bands)
    if not MIN_BANDS <= bands <= MAX_BANDS:
        raise ValueError(f"bands must be between {MIN_BANDS} and {MAX_BANDS}, got {bands}")
    return bands

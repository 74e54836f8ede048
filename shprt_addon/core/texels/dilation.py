"""Growing UV islands into their margins (seams), so filtering and mipmaps never reach an empty texel. No bpy use.

Every empty texel within ``pixels`` texels (Chebyshev distance: rings of the 8
neighbours) of a covered one takes the value of its nearest covered texel, found
ring by ring: in ring r an empty texel copies the source of its first filled
neighbour (the 4 edge neighbours before the 4 diagonal ones, in a fixed order), and
that neighbour's source lies at distance r - 1 from it. Values are copied, never
averaged, so packed codes dilate as exactly as floats. Covered texels are never
overwritten, so islands do not bleed into each other.
"""

import numpy as np

#: Neighbour order: edge neighbours first (the nearer ones in Euclidean terms), then diagonals.
NEIGHBOURS = ((0, -1), (0, 1), (-1, 0), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))


def default_dilation(width, height):
    """Texels of margin by default: max(2, the larger side / 256), enough for the mip levels that matter."""
    return max(2, max(int(width), int(height)) // 256)


def check_dilation(pixels):
    if isinstance(pixels, bool) or int(pixels) != pixels or not 0 <= int(pixels) <= 4096:
        raise ValueError(f"dilation must be a whole number of texels from 0 to 4096, got {pixels!r}")
    return int(pixels)


def dilation_sources(covered, pixels):
    """(h, w) int64: for each texel the flat index of the covered texel whose value it takes, or -1.

    covered : (h, w) bool. pixels : rings to grow (0: covered texels only).
    """
    covered = np.asarray(covered, dtype=bool)
    h, w = covered.shape
    dtype = np.int32 if h * w < 2 ** 31 else np.int64
    source = np.where(covered, np.arange(h * w, dtype=dtype).reshape(h, w), -1).astype(dtype)
    for _ in range(check_dilation(pixels)):
        filled = source >= 0
        if filled.all():
            break
        grown = source.copy()
        for dy, dx in NEIGHBOURS:
            # neighbour (y + dy, x + dx) of every texel, -1 beyond the border
            shifted = np.full_like(source, -1)
            ys = slice(max(0, -dy), h - max(0, dy))
            yd = slice(max(0, dy), h - max(0, -dy))
            xs = slice(max(0, -dx), w - max(0, dx))
            xd = slice(max(0, dx), w - max(0, -dx))
            shifted[ys, xs] = source[yd, xd]
            take = (grown < 0) & (shifted >= 0)
            grown[take] = shifted[take]
        source = grown
    return source.astype(np.int64)


def apply_sources(values, source):
    """(h * w, k) values gathered through dilation_sources: empty texels keep 0 (values: (h * w, k))."""
    values = np.asarray(values)
    flat = source.ravel()
    out = np.zeros_like(values)
    filled = flat >= 0
    out[filled] = values[flat[filled]]
    return out

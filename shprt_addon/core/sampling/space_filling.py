"""The order of points along a Hilbert curve, so that neighbours in the order are neighbours in space. No bpy use.

Used for the order of the fixed ray directions (core/bake/transfer.py: FixedDirectionTable):
the packet loop traces eight consecutive rays of a point together (raytrace/native), and
Embree's packet traversal is faster the closer together the eight directions are. Along the
spiral of the spherical-Fibonacci set, consecutive directions are a golden angle apart in
azimuth; along a Hilbert curve over the disk they are neighbours (docs/NOTES-bake.md,
"The order of a point's rays").
"""

import numpy as np

#: Bits per axis of the Hilbert grid: 2^16 cells a side, far finer than any two directions of
#: even 2^20 rays (about 2^-10 apart), so no two directions share a cell and the order is strict.
HILBERT_BITS = 16


def hilbert_index(ix, iy, bits=HILBERT_BITS):
    """(n,) int64 distance along the Hilbert curve of the cells (ix, iy), integers in [0, 2^bits).

    The classic rotate-and-reflect walk from the largest quadrant down (the xy2d of Hilbert's
    curve), every point at once; tests/core/test_space_filling.py holds it to the one-point loop.
    """
    x = np.asarray(ix, dtype=np.int64).copy()
    y = np.asarray(iy, dtype=np.int64).copy()
    n = 1 << bits
    d = np.zeros_like(x)
    s = n >> 1
    while s > 0:
        rx = (x & s) > 0
        ry = (y & s) > 0
        d += s * s * ((3 * rx.astype(np.int64)) ^ ry.astype(np.int64))
        # Rotate the quadrant so that the curve inside it runs as in the whole square.
        flip = ~ry
        mirror = flip & rx
        x = np.where(mirror, s - 1 - (x & (s - 1)), x & (s - 1))
        y = np.where(mirror, s - 1 - (y & (s - 1)), y & (s - 1))
        x, y = np.where(flip, y, x), np.where(flip, x, y)
        s >>= 1
    return d


def hilbert_order(xs, ys, bits=HILBERT_BITS):
    """(n,) int64 permutation putting points of the square [-1, 1]^2 in Hilbert-curve order.

    xs, ys : (n,) float coordinates in [-1, 1] (a unit disk's points). Ties (two points in one
    cell) keep their given order.
    """
    cells = (1 << bits) - 1
    to_cell = lambda v: np.clip(np.floor((np.asarray(v, dtype=np.float64) + 1.0) * 0.5 * (cells + 1)), 0, cells)
    return np.argsort(hilbert_index(to_cell(xs), to_cell(ys), bits), kind="stable")

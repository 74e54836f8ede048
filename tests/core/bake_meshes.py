"""Small meshes with known answers for the transfer tests, and the constants those answers share.

Imported by tests/core/test_transfer.py, test_extremes.py and test_auto_preset.py (pytest puts
this folder on sys.path). No bpy use.
"""

import math

import numpy as np

from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene

#: float64 rounding through the fixed-point sums (2^-bits per ray) and the rotation fit.
ROUNDING = 1e-9
Y00_PI = math.sqrt(math.pi) / 2          # pi * Y00: T_0 of an unoccluded point


def grid(size=1.0, n=4, z=0.0):
    """(vertices, triangles) of a square grid in the plane z, from -size to size."""
    xs = np.linspace(-size, size, n + 1)
    x, y = np.meshgrid(xs, xs)
    v = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def closed_box(half=1.0):
    """(vertices, triangles) of a closed axis-aligned cube of half-size ``half``."""
    v = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def embree(vertices, triangles):
    return EmbreeOccluder(TriangleScene(vertices, triangles))


def parallel_square_form_factor(half_side, height):
    """Form factor from a point to a parallel square centred above it (Howell's catalogue, C-11, four corners)."""
    a = b = half_side / height
    one = (a / math.sqrt(1 + a * a) * math.atan(b / math.sqrt(1 + a * a))
           + b / math.sqrt(1 + b * b) * math.atan(a / math.sqrt(1 + b * b))) / (2 * math.pi)
    return 4 * one


def soup(n_triangles, seed):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1, 1, (n_triangles, 1, 3))
    v = (centres + 0.4 * rng.normal(size=(n_triangles, 3, 3))).reshape(-1, 3)
    return v, np.arange(3 * n_triangles).reshape(-1, 3)

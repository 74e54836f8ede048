"""Orthonormal frames about vertex normals, turned by a random azimuth. No bpy use."""

import math

import numpy as np

from .hash_random import uniform_floats


def frames_from_normals(normals):
    """(n, 3, 3) float64 rotations whose columns are (tangent, bitangent, normal).

    Branchless construction of Duff et al. 2017, "Building an Orthonormal Basis,
    Revisited" (JCGT 6(1)), continuous everywhere but across z = 0's sign flip.
    """
    n = np.asarray(normals, dtype=np.float64)
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    sign = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    frames = np.empty((n.shape[0], 3, 3), dtype=np.float64)
    frames[:, :, 0] = np.stack([1.0 + sign * x * x * a, sign * b, -sign * x], axis=1)
    frames[:, :, 1] = np.stack([b, sign + y * y * a, -y], axis=1)
    frames[:, :, 2] = n
    return frames


def turn_frames(frames, angles):
    """Frames turned about their normal (third column) by ``angles`` (n,) radians."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    t, b = frames[:, :, 0], frames[:, :, 1]
    out = frames.copy()
    out[:, :, 0] = c * t + s * b
    out[:, :, 1] = -s * t + c * b
    return out


def random_azimuth_frames(normals, seed, point_indices):
    """:func:`frames_from_normals` turned by a hashed azimuth of (seed, point index)."""
    angles = 2.0 * math.pi * uniform_floats(seed, point_indices, stream=0)
    return turn_frames(frames_from_normals(normals), angles)

"""Looking up an environment image in world directions (nearest texel). No bpy use.

Used to show a world in previews and to build rotated test environments; the
projection itself never resamples (it integrates the texels where they are).
"""

import numpy as np

from .equirect import direction_to_equirect_uv

PROJECTIONS = ("EQUIRECTANGULAR", "MIRROR_BALL")

def direction_to_mirror_ball_uv(directions):
    """(n, 2) float64 (u, v from the bottom) of unit directions; inverse of the ball map.

    Cycles' direction_to_mirrorball: d - (0, 1, 0), divided by 2 sqrt((1 - d_y) / 2),
    gives the ball normal's (x, z) in [-1, 1].
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    div = 2.0 * np.sqrt(np.clip(0.5 * (1.0 - d[:, 1]), 0.0, None))
    safe = np.where(div > 0.0, div, 1.0)
    nx = np.where(div > 0.0, d[:, 0] / safe, 0.0)
    nz = np.where(div > 0.0, d[:, 2] / safe, 0.0)
    return np.stack([0.5 * (nx + 1.0), 0.5 * (nz + 1.0)], axis=1)

def lookup_environment(pixels, directions, projection="EQUIRECTANGULAR", rotation=None):
    """Radiance of an environment image in world directions, nearest texel.

    pixels : (h, w, c) float, row 0 at the bottom.
    directions : (n, 3) unit world directions.
    rotation : optional (3, 3); the texture is looked up at ``rotation @ d`` (a
        Mapping node's rotation, see blender/scene/world_reader.py).
    Returns (n, c) float array.
    """
    if projection not in PROJECTIONS:
        raise ValueError(f"unknown environment projection {projection!r}")
    pixels = np.asarray(pixels)
    h, w = pixels.shape[:2]
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    if rotation is not None:
        d = d @ np.asarray(rotation, dtype=np.float64).T
    uv = direction_to_equirect_uv(d) if projection == "EQUIRECTANGULAR" else direction_to_mirror_ball_uv(d)
    cols = np.clip(np.floor(uv[:, 0] * w).astype(np.int64), 0, w - 1)
    rows = np.clip(np.floor(uv[:, 1] * h).astype(np.int64), 0, h - 1)
    return pixels[rows, cols]


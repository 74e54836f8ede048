"""Blender's equirectangular (lat-long) convention and exact texel measures. No bpy use.

Checked against Cycles (docs/NOTES-blender.md): for an image of W x H
texels stored as Blender stores pixels (row 0 at the BOTTOM),

    u = (col + .5) / W,  v = (row + .5) / H
    phi = pi - 2 pi u,   elevation = pi (v - .5)
    d = (cos elev cos phi, cos elev sin phi, sin elev)

so u = .5 looks along +X, u = .25 along +Y, and the top row is +Z.

A texel spans the elevations [e0, e1] and azimuths [phi0, phi1]; its exact solid
angle is (phi1 - phi0)(sin e1 - sin e0) = (2 pi / W)(sin e1 - sin e0). Ko & Ko's
formula (Ko and Ko 2008, after Ramamoorthi's prefilter.c) weights a texel by the
Jacobian at its centre instead; reference/equirect_reference.py keeps that
approximation, to measure the difference (docs/NOTES-projection.md).
"""

import math

import numpy as np


def equirect_row_elevation_edges(height):
    """(height + 1,) float64: the elevations of the row boundaries, bottom to top."""
    return math.pi * (np.arange(height + 1, dtype=np.float64) / height - 0.5)


def equirect_column_azimuth_edges(width):
    """(width + 1,) float64: phi at the column boundaries; decreasing, since phi = pi - 2 pi u."""
    return math.pi - 2.0 * math.pi * np.arange(width + 1, dtype=np.float64) / width


def equirect_texel_solid_angles(width, height):
    """(height,) float64: the exact solid angle of one texel in each row.

    Every texel of a row has the same solid angle; the sum over the image is 4 pi
    up to rounding.
    """
    edges = equirect_row_elevation_edges(height)
    # sin e1 - sin e0 = 2 cos((e0 + e1) / 2) sin((e1 - e0) / 2): no cancellation at the poles.
    centres = 0.5 * (edges[:-1] + edges[1:])
    return (2.0 * math.pi / width) * 2.0 * np.cos(centres) * np.sin(0.5 * math.pi / height)


def equirect_directions(width, height):
    """(height, width, 3) float64: unit direction of every texel centre, row 0 at the bottom."""
    u = (np.arange(width, dtype=np.float64) + 0.5) / width
    v = (np.arange(height, dtype=np.float64) + 0.5) / height
    phi = math.pi - 2.0 * math.pi * u
    elevation = math.pi * (v - 0.5)
    cos_e = np.cos(elevation)[:, None]
    out = np.empty((height, width, 3), dtype=np.float64)
    out[..., 0] = cos_e * np.cos(phi)[None, :]
    out[..., 1] = cos_e * np.sin(phi)[None, :]
    out[..., 2] = np.sin(elevation)[:, None]
    return out


def direction_to_equirect_uv(directions):
    """(n, 2) float64 texture coordinates (u, v in [0, 1], v from the bottom) of unit directions."""
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    u = 0.5 - np.arctan2(d[:, 1], d[:, 0]) / (2.0 * math.pi)
    v = 0.5 + np.arcsin(np.clip(d[:, 2], -1.0, 1.0)) / math.pi
    return np.stack([u % 1.0, v], axis=1)

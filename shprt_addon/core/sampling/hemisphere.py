"""Cosine-weighted ray directions on the hemisphere about +Z (a vertex's local frame). No bpy use.

Every sampler here draws directions with density cos(theta) / pi, so a ray's
weight in the transfer integral T_k = integral of V max(0, n.w) Y_k dw is
simply pi / rays (Ko & Ko's ``grayness /= pdf`` with a cosine pdf; no rays are
wasted below the horizon, unlike Ko & Ko's uniform hemisphere and its H > 0 test).

Samplers (the bake's ``sampler`` setting):

- ``'fibonacci'``: one fixed spherical-Fibonacci set on the unit disk, lifted to
  the hemisphere (Malley's method), the same for every vertex; each vertex turns it
  by a random azimuth about its normal. Fixed directions let the bake precompute
  their SH values, so projecting is one matrix product (transfer.py).
- ``'stratified'``: Ko & Ko's "stratified2D", a jittered grid per vertex through
  the concentric square-to-disk map (Shirley and Chiu 1997).
- ``'sobol'``: a 2-D Sobol sequence with hash-based Owen scrambling per vertex
  (Burley 2020, "Practical Hash-based Owen Scrambling"), concentric map.
"""

import math

import numpy as np

from .hash_random import hash_uint32, uniform_floats

SAMPLERS = ("fibonacci", "stratified", "sobol")

_GOLDEN_FRACTION = (math.sqrt(5.0) - 1.0) / 2.0


def check_sampler(sampler):
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    return sampler


def disk_to_cosine_hemisphere(xs, ys):
    """Points of the unit disk lifted to the hemisphere: (..., 3) float64 (Malley's method)."""
    z = np.sqrt(np.clip(1.0 - xs * xs - ys * ys, 0.0, None))
    return np.stack([xs, ys, z], axis=-1)


def square_to_disk_concentric(u1, u2):
    """Shirley-Chiu concentric map of [0, 1)^2 to the unit disk; keeps strata compact."""
    a, b = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
    first = np.abs(a) > np.abs(b)
    safe_a = np.where(a == 0.0, 1.0, a)
    safe_b = np.where(b == 0.0, 1.0, b)
    r = np.where(first, a, b)
    phi = np.where(first, (math.pi / 4.0) * (b / safe_a), math.pi / 2.0 - (math.pi / 4.0) * (a / safe_b))
    r = np.where((a == 0.0) & (b == 0.0), 0.0, r)
    return r * np.cos(phi), r * np.sin(phi)


def fibonacci_hemisphere(rays):
    """(rays, 3) float64: the fixed cosine-weighted spherical-Fibonacci directions.

    Point i of the disk has radius sqrt((i + 1/2) / rays) (equal areas) and azimuth
    2 pi i / golden ratio (Marques et al. 2013); lifting the disk gives density cos/pi.
    """
    i = np.arange(rays, dtype=np.float64)
    r = np.sqrt((i + 0.5) / rays)
    phi = 2.0 * math.pi * ((i * _GOLDEN_FRACTION) % 1.0)
    return disk_to_cosine_hemisphere(r * np.cos(phi), r * np.sin(phi))


def stratified_grid_shape(rays):
    """(columns, rows) of the jittered grid: the most square factorisation of ``rays``."""
    columns = int(math.isqrt(rays))
    while rays % columns:
        columns -= 1
    return columns, rays // columns


def stratified_hemisphere(rays, seed, point_indices):
    """(points, rays, 3) float64: a jittered grid per sample point (Ko & Ko's stratified2D)."""
    columns, rows = stratified_grid_shape(rays)
    points = len(point_indices)
    ray_ids = (np.asarray(point_indices, dtype=np.uint64)[:, None] * np.uint64(rays)
               + np.arange(rays, dtype=np.uint64)[None, :]).ravel()
    jitter_x = uniform_floats(seed, ray_ids, 1).reshape(points, rays)
    jitter_y = uniform_floats(seed, ray_ids, 2).reshape(points, rays)
    cell = np.arange(rays)
    u1 = ((cell % columns)[None, :] + jitter_x) / columns
    u2 = ((cell // columns)[None, :] + jitter_y) / rows
    return disk_to_cosine_hemisphere(*square_to_disk_concentric(u1, u2))


def _reverse_bits32(x):
    x = x.astype(np.uint32)
    x = ((x >> np.uint32(1)) & np.uint32(0x55555555)) | ((x & np.uint32(0x55555555)) << np.uint32(1))
    x = ((x >> np.uint32(2)) & np.uint32(0x33333333)) | ((x & np.uint32(0x33333333)) << np.uint32(2))
    x = ((x >> np.uint32(4)) & np.uint32(0x0F0F0F0F)) | ((x & np.uint32(0x0F0F0F0F)) << np.uint32(4))
    x = ((x >> np.uint32(8)) & np.uint32(0x00FF00FF)) | ((x & np.uint32(0x00FF00FF)) << np.uint32(8))
    return (x >> np.uint32(16)) | (x << np.uint32(16))


def _laine_karras_permutation(x, seeds):
    with np.errstate(over="ignore"):
        x = x + seeds
        x ^= x * np.uint32(0x6C50B47C)
        x ^= x * np.uint32(0xB82F1E52)
        x ^= x * np.uint32(0xC7AFE638)
        x ^= x * np.uint32(0x8D22F6E6)
    return x


def _nested_uniform_scramble(x, seeds):
    """Owen scrambling of 32-bit fixed-point values, one seed per value (Burley 2020, listing 2)."""
    return _reverse_bits32(_laine_karras_permutation(_reverse_bits32(x), seeds))


def _sobol_dimension_1(indices):
    """The second Sobol dimension (primitive polynomial x + 1) as 32-bit fixed point."""
    out = np.zeros_like(indices, dtype=np.uint32)
    v = np.uint32(1 << 31)
    i = indices.astype(np.uint32)
    for _ in range(32):
        out ^= np.where(i & np.uint32(1), v, np.uint32(0))
        i = i >> np.uint32(1)
        v = v ^ (v >> np.uint32(1))
    return out


def sobol_owen_hemisphere(rays, seed, point_indices):
    """(points, rays, 3) float64: an Owen-scrambled 2-D Sobol set per sample point."""
    points = len(point_indices)
    point_ids = np.asarray(point_indices, dtype=np.uint64)
    seeds = [np.repeat(hash_uint32(seed, point_ids, stream), rays) for stream in (3, 4, 5)]
    index = np.tile(np.arange(rays, dtype=np.uint32), points)
    shuffled = _nested_uniform_scramble(index, seeds[0])
    x0 = _nested_uniform_scramble(_reverse_bits32(shuffled), seeds[1])   # dim 0: van der Corput
    x1 = _nested_uniform_scramble(_sobol_dimension_1(shuffled), seeds[2])
    u1 = (x0 >> np.uint32(8)).astype(np.float64) * 2.0 ** -24 + 2.0 ** -25
    u2 = (x1 >> np.uint32(8)).astype(np.float64) * 2.0 ** -24 + 2.0 ** -25
    return disk_to_cosine_hemisphere(*square_to_disk_concentric(u1, u2)).reshape(points, rays, 3)

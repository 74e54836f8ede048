"""Texel maps as image pixels: float transfer in RGBA float images, packed codes in 8-bit RGBA. No bpy use.

Float maps: map i holds coefficients 3i, 3i + 1, 3i + 2 in R, G, B (coefficient k in
channel k - 3i), alpha 1 where a texel has a value (covered or dilated), 0 elsewhere,
like the vertex attributes SHPRT_T0..T2 (4 and 5 bands: T3.. as there).

Packed codes: image j holds bytes 4j .. 4j + 3 of each texel's code in R, G, B, A, the
bytes of the vertex codes (SHPRT_Q0.. big-endian words: b0 is R). Bytes are not
numbers that filter: the mean of two codes' bytes decodes to neither, so a decoder
must fetch these texels without filtering (nearest, no mipmaps), and an image
sampler that interpolates (Linear, Cubic) gives wrong transfer wherever neighbouring
codes differ. The float maps filter correctly.
"""

import numpy as np

from ..bands import bands_from_n_coeffs


def float_map_count(coefficients):
    return -(-int(coefficients) // 3)


def float_map_pixels(values, filled):
    """List of (texels, 4) float32 RGBA: values (texels, bands**2), filled (texels,) bool."""
    values = np.asarray(values)
    bands_from_n_coeffs(values.shape[1])
    maps = []
    for i in range(float_map_count(values.shape[1])):
        rgba = np.zeros((values.shape[0], 4), dtype=np.float32)
        part = values[:, 3 * i:3 * i + 3]
        rgba[:, :part.shape[1]] = part
        rgba[:, 3] = filled
        maps.append(rgba)
    return maps


def packed_map_bytes(codes):
    """List of (texels, 4) uint8 RGBA from codes (texels, bytes) uint8: bytes 4j .. 4j + 3 in image j."""
    codes = np.asarray(codes, dtype=np.uint8)
    count = -(-codes.shape[1] // 4)
    padded = np.zeros((codes.shape[0], 4 * count), dtype=np.uint8)
    padded[:, :codes.shape[1]] = codes
    return [np.ascontiguousarray(padded[:, 4 * j:4 * j + 4]) for j in range(count)]


def codes_from_packed_maps(maps, byte_count):
    """(texels, bytes) uint8: the inverse of packed_map_bytes."""
    return np.concatenate([np.asarray(m, dtype=np.uint8) for m in maps], axis=1)[:, :byte_count]


def float_map_names(object_name, coefficients):
    """['<object>_SHPRT_T0', ...]."""
    return [f"{object_name}_SHPRT_T{i}" for i in range(float_map_count(coefficients))]


def packed_map_names(object_name, byte_count):
    """['<object>_SHPRT_Q0', ...]: one per 4 bytes of code."""
    return [f"{object_name}_SHPRT_Q{j}" for j in range(-(-int(byte_count) // 4))]

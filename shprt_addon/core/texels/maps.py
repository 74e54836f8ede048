"""Texel maps as image pixels: float transfer in RGBA float images, packed codes in 8-bit RGBA. No bpy use.

Float maps: map i holds coefficients 3i, 3i + 1, 3i + 2 in R, G, B (coefficient k in
channel k - 3i), alpha 1 where a texel has a value (covered or dilated), 0 elsewhere,
like the vertex attributes SHPRT_T0..T2 (4 and 5 bands: T3.. as there).

RGB maps (a bake with bounces): <object>_SHPRT_TR0.., _TG0.., _TB0.. hold the total
transfer (direct + bounces) of one colour channel each, laid out as the float maps.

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


def packed_map_bytes(codes):
    """List of (texels, 4) uint8 RGBA from codes (texels, bytes) uint8: bytes 4j .. 4j + 3 in image j."""
    codes = np.asarray(codes, dtype=np.uint8)
    maps = []
    for j in range(-(-codes.shape[1] // 4)):           # one image at a time: no padded copy of all codes
        rgba = np.zeros((codes.shape[0], 4), dtype=np.uint8)
        part = codes[:, 4 * j:4 * j + 4]
        rgba[:, :part.shape[1]] = part
        maps.append(rgba)
    return maps


def codes_from_packed_maps(maps, byte_count):
    """(texels, bytes) uint8: the inverse of packed_map_bytes."""
    return np.concatenate([np.asarray(m, dtype=np.uint8) for m in maps], axis=1)[:, :byte_count]


def decoded_map_names(object_name, coefficients):
    """['<object>_SHPRT_D0', ...]: the preview's float maps of a packed bake's decoded transfer."""
    return [f"{object_name}_SHPRT_D{i}" for i in range(float_map_count(coefficients))]


#: Texels decoded at a time (decoded_float_maps): the float64 decode of one block is
#: DECODE_BLOCK x 9 x 8 bytes (19 MB), whatever the map's size.
DECODE_BLOCK = 1 << 18


def decoded_float_maps(packed, codec, coefficients):
    """List of (texels, 4) float32 RGBA maps (float_map_names' layout, alpha 1) of the decode of
    packed (texels, bytes) uint8 codes by ``codec`` (core/codec/compression.py: Codec.decode, the
    decoder every other decode is tested against), block by block."""
    packed = np.asarray(packed, dtype=np.uint8)
    maps = [np.zeros((packed.shape[0], 4), dtype=np.float32) for _ in range(float_map_count(coefficients))]
    for rgba in maps:
        rgba[:, 3] = 1.0
    for start in range(0, packed.shape[0], DECODE_BLOCK):
        block = codec.decode(packed[start:start + DECODE_BLOCK])[:, :coefficients]
        for i, rgba in enumerate(maps):
            part = block[:, 3 * i:3 * i + 3]
            rgba[start:start + block.shape[0], :part.shape[1]] = part
    return maps


def decoded_rgb_float_maps(streams, codec, coefficients):
    """Per channel R, G, B, a list of (texels, 4) float32 RGBA maps (float_map_names' layout, alpha 1) of the
    decode of RGB codes {stream: (texels, bytes) uint8} by an RGBCodec (core/codec/rgb_codecs.py), block by block."""
    count = next(iter(streams.values())).shape[0]
    maps = [[np.zeros((count, 4), dtype=np.float32) for _ in range(float_map_count(coefficients))] for _ in range(3)]
    for channel in maps:
        for rgba in channel:
            rgba[:, 3] = 1.0
    for start in range(0, count, DECODE_BLOCK):
        block = codec.decode({s: np.asarray(codes[start:start + DECODE_BLOCK], dtype=np.uint8)
                              for s, codes in streams.items()})[:, :coefficients]
        for c, channel in enumerate(maps):
            for i, rgba in enumerate(channel):
                part = block[:, 3 * i:3 * i + 3, c]
                rgba[start:start + block.shape[0], :part.shape[1]] = part
    return maps


def float_map_names(object_name, coefficients):
    """['<object>_SHPRT_T0', ...]."""
    return [f"{object_name}_SHPRT_T{i}" for i in range(float_map_count(coefficients))]


#: The colour channels of the RGB maps of a bake with bounces, in their names' order.
RGB_CHANNELS = ("R", "G", "B")


def rgb_map_names(object_name, coefficients):
    """[['<object>_SHPRT_TR0', ...], ['<object>_SHPRT_TG0', ...], ['<object>_SHPRT_TB0', ...]]: per
    colour channel, the float maps of the total transfer with bounces (each laid out as float_map_names',
    like the vertex attributes SHPRT_TR0.. of a vertex bake with bounces)."""
    return [[f"{object_name}_SHPRT_T{c}{i}" for i in range(float_map_count(coefficients))] for c in RGB_CHANNELS]


def rgb_code_map_names(object_name, stream, byte_count):
    """['<object>_SHPRT_QR0', ...]: one per 4 bytes of stream ``stream``'s RGB code (R, G, B, or M), as the
    vertex attributes SHPRT_QR0.. of a vertex bake's RGB codes."""
    return [f"{object_name}_SHPRT_Q{stream}{j}" for j in range(-(-int(byte_count) // 4))]


def rgb_decoded_map_names(object_name, coefficients):
    """Per channel R, G, B, ['<object>_SHPRT_DR0', ...]: the preview's float maps of the RGB codes' decode."""
    return [[f"{object_name}_SHPRT_D{c}{i}" for i in range(float_map_count(coefficients))] for c in RGB_CHANNELS]


def packed_map_names(object_name, byte_count):
    """['<object>_SHPRT_Q0', ...]: one per 4 bytes of code."""
    return [f"{object_name}_SHPRT_Q{j}" for j in range(-(-int(byte_count) // 4))]


class FloatMapArrays:
    """The float maps of one bake as they fill: ``maps`` a list of (texels, 4) float32 RGBA arrays.

    Tiles write their texels' sums straight into the image-sized RGBA arrays (no second
    image-sized copy of the transfer), islands are dilated in place, and the arrays are
    what the images are made from: a 4096^2 bake holds 3 x 268 MB here, the images' own
    copies beside them, and a tile's working set.
    """

    def __init__(self, texel_count, coefficients):
        self.coefficients = int(coefficients)
        self.maps = [np.zeros((texel_count, 4), dtype=np.float32) for _ in range(float_map_count(coefficients))]
        self.squares = np.zeros(self.coefficients)          # sum over covered texels of T_k^2

    def write(self, texels, values):
        """Texels (c,) get values (c, coefficients) float, alpha 1."""
        values = np.asarray(values, dtype=np.float64)
        self.squares += np.sum(values * values, axis=0)
        for i, rgba in enumerate(self.maps):
            part = values[:, 3 * i:3 * i + 3]
            rgba[texels, :part.shape[1]] = part
            rgba[texels, 3] = 1.0

    def dilate(self, source):
        """Fill each empty texel whose dilation source (texels,) int is >= 0 from that texel (in place)."""
        grown = np.flatnonzero((source >= 0) & (self.maps[0][:, 3] == 0))
        for rgba in self.maps:
            rgba[grown] = rgba[source[grown]]

    def values(self, texels):
        """(c, coefficients) float64 transfer of texels (c,)."""
        return np.concatenate([m[texels, :3] for m in self.maps], axis=1)[:, :self.coefficients].astype(np.float64)

    def energy(self):
        """The share of each coefficient in sum_k T_k^2 over the covered texels (metrics.energy_by_coefficient)."""
        total = self.squares.sum()
        return (self.squares / total if total > 0 else self.squares).tolist()


def nearest_texels(uv, width, height):
    """(n,) int64 flat index (row-major, row 0 at v = 0) of the texel under each uv (n, 2): what a
    nearest fetch (Closest, texelFetch) reads; uv outside [0, 1] takes the edge texel."""
    uv = np.asarray(uv, dtype=np.float64)
    x = np.clip(np.floor(uv[:, 0] * width), 0, width - 1).astype(np.int64)
    y = np.clip(np.floor(uv[:, 1] * height), 0, height - 1).astype(np.int64)
    return y * width + x


def sample_maps_bilinear(maps, width, height, uv, coefficients):
    """(n, coefficients) float64: float maps (float_map_names' layout, each (w * h, 4)) filtered bilinearly at
    uv (n, 2), texel centres at ((i + 0.5) / w, (j + 0.5) / h), clamped at the borders (Blender's Linear with
    Extend, glTF's LINEAR with CLAMP_TO_EDGE)."""
    uv = np.asarray(uv, dtype=np.float64)
    x = np.clip(uv[:, 0] * width - 0.5, 0.0, width - 1.0)
    y = np.clip(uv[:, 1] * height - 0.5, 0.0, height - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), width - 1)
    y0 = np.minimum(np.floor(y).astype(np.int64), height - 1)
    x1, y1 = np.minimum(x0 + 1, width - 1), np.minimum(y0 + 1, height - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    corners = [((y0 * width + x0), (1 - fx) * (1 - fy)), ((y0 * width + x1), fx * (1 - fy)),
               ((y1 * width + x0), (1 - fx) * fy), ((y1 * width + x1), fx * fy)]
    out = np.zeros((uv.shape[0], 3 * len(maps)))
    for i, rgba in enumerate(maps):
        for texel, weight in corners:
            out[:, 3 * i:3 * i + 3] += rgba[texel, :3] * weight
    return out[:, :coefficients]

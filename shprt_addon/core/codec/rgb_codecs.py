"""Compressing RGB transfer (direct + bounces per channel), measured against each other. No bpy use.

Ko & Ko, "Generalize to Interreflections": "Use 3x48 or 3x32 bits per sample, or pack a
5,6,5 color with one of the 48 bit PRT methods." The three, for (e, k, 3) transfer T_c:

- '3x48': each channel's transfer with its own M2 codec (18 bytes a vertex);
- '3x32': each channel with its own M4 codec (12 bytes);
- '48+565': one M2 codec of the channel mean T_m = (T_R + T_G + T_B) / 3 and, per vertex,
  a 5,6,5 colour s = (s_R, s_G, s_B) with T_c ~ s_c * decode(T_m) (8 bytes). The colour is
  fitted to the *decoded* base, by least squares over the coefficients against the float
  T_c, so that it also absorbs part of the base's quantization error: the result is the
  closest that base can be scaled to the RGB float transfer. Each channel's scale is
  quantized uniformly (midrise) over its range on the mesh, kept like the codecs' levels.

These are measurements (benchmarks/measure_rgb_codecs.py, docs/NOTES-bounces.md); the bake
writes the RGB transfer as float attributes only.
"""

import numpy as np

from .compression import design_codec

RGB_SCHEMES = ("3x48", "3x32", "48+565")
#: Bits of the colour's R, G, B scale in '48+565' (green, where the eye is most sensitive, gets 6).
COLOUR_BITS = (5, 6, 5)


def _channel_codec(transfer, method):
    codec = design_codec(transfer, method)
    return codec, codec.decode(codec.encode(transfer))


def quantize_uniform(values, bits):
    """(values rounded to 2**bits midrise levels over their own range, levels (2**bits,))."""
    low, high = float(values.min()), float(values.max())
    count = 2 ** bits
    if high <= low:
        return np.full_like(values, low), np.full(count, low)
    step = (high - low) / count
    levels = low + step * (np.arange(count) + 0.5)
    codes = np.clip(np.floor((values - low) / step), 0, count - 1).astype(np.int64)
    return levels[codes], levels


def encode_rgb(transfer_rgb, scheme):
    """(bytes per vertex, (e, k, 3) decoded transfer) of RGB transfer (e, k, 3) under ``scheme``."""
    t = np.asarray(transfer_rgb, dtype=np.float64)
    if scheme not in RGB_SCHEMES:
        raise ValueError(f"scheme must be one of {', '.join(RGB_SCHEMES)}, got {scheme!r}")
    if scheme in ("3x48", "3x32"):
        method = "M2" if scheme == "3x48" else "M4"
        decoded = np.empty_like(t)
        size = 0
        for c in range(3):
            codec, decoded[:, :, c] = _channel_codec(np.ascontiguousarray(t[:, :, c]), method)
            size += codec.bytes_per_vertex
        return size, decoded
    codec, base = _channel_codec(t.mean(axis=2), "M2")
    norm = np.einsum("ek,ek->e", base, base)
    scales = np.einsum("ekc,ek->ec", t, base) / np.where(norm > 0, norm, 1.0)[:, None]
    scales[norm <= 0] = 1.0
    quantized = np.stack([quantize_uniform(scales[:, c], COLOUR_BITS[c])[0] for c in range(3)], axis=1)
    return codec.bytes_per_vertex + sum(COLOUR_BITS) // 8, base[:, :, None] * quantized[:, None, :]


def rgb_shaded_error(original, decoded, light):
    """RMS of E_c = sum_k L_k,c T_k,c, decoded against float, over vertices and channels, in % of
    the mean E (light (k, 3))."""
    light = np.asarray(light, dtype=np.float64)[:original.shape[1]]
    e = np.einsum("ekc,kc->ec", original, light)
    e_hat = np.einsum("ekc,kc->ec", decoded, light)
    return 100.0 * float(np.sqrt(np.mean((e_hat - e) ** 2))) / float(np.abs(e).mean())

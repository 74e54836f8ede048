"""The packed codes of a texel bake, in bounded memory: the codec designed on a bounded set of texels,
the texels encoded block by block. No bpy use.

A vertex bake designs its codec on every vertex and encodes them at once
(blender/bake/bake_job.py: compression_figures). A 4096^2 map covers millions of
texels, and doing the same would hold several float64 copies of all of them (the
transfer, its column-major copy, the decode: about 0.3 GB each for 4.6 million
texels). Here:

- **Design** (:func:`design_transfer`): on every covered texel when there are at most
  DESIGN_TEXELS, else on DESIGN_TEXELS of them drawn without replacement (fixed seed)
  together with each coefficient's smallest and largest texel. Every coefficient's
  range is then the whole map's, and a uniform quantizer (M1, M2, M4, M3's uniform
  fields, the quantizer kinds mid-rise and mid-tread) depends on nothing else, so
  those codes are the same as a design on every texel. A Lloyd-Max field (M3's
  coefficients 5-8, the automatic allocation's choices) is designed on a random
  2^16 of its values (compression.DESIGN_SAMPLE) either way; drawn from the design
  set instead of from all texels, its levels can move slightly.
- **Encoding and figures** (:func:`encode_in_blocks`): CODE_BLOCK texels at a time,
  the error figures gathered as sums and extremes and finished by the same formulas
  as a vertex bake's (core/codec/metrics.py: coefficient_figures, shaded_figures).

The float transfer is read, never changed: the float maps are the same bits whatever
the method.
"""

import numpy as np

from ..codec.metrics import coefficient_figures, shaded_figures, shading_luminance

#: Texels a codec is designed on at most (75 MB of float64 for 9 coefficients): 16 times
#: the Lloyd-Max design sample, and more than a 2048^2 map of the bunny covers.
DESIGN_TEXELS = 1 << 20
#: Texels encoded at a time: a block's float64 transfer and decode are 19 MB each.
CODE_BLOCK = 1 << 18
#: The design set's draw: fixed, so a bake is deterministic.
DESIGN_SEED = 0


def _blocks(count, block):
    for start in range(0, count, block):
        yield start, min(count, start + block)


def design_transfer(values, count, limit=DESIGN_TEXELS, block=CODE_BLOCK):
    """(d, k) float64 transfer to design the codec on, d <= limit + 2k.

    values : function (positions (m,) int64) -> (m, k) float64 transfer of those covered texels
    (numbered 0 .. count - 1 in a fixed order); count : covered texels. Every texel when
    count <= limit; else ``limit`` texels drawn without replacement (DESIGN_SEED) and each
    coefficient's first smallest and first largest texel, in texel order.
    """
    if count <= limit:
        return values(np.arange(count))
    lowest = highest = None
    for start, stop in _blocks(count, block):
        part = values(np.arange(start, stop))
        if lowest is None:
            k = part.shape[1]
            lowest, low_at = np.full(k, np.inf), np.zeros(k, dtype=np.int64)
            highest, high_at = np.full(k, -np.inf), np.zeros(k, dtype=np.int64)
        low, high = part.min(axis=0), part.max(axis=0)
        lower, higher = low < lowest, high > highest
        lowest[lower], low_at[lower] = low[lower], start + part.argmin(axis=0)[lower]
        highest[higher], high_at[higher] = high[higher], start + part.argmax(axis=0)[higher]
    picks = np.random.default_rng(DESIGN_SEED).choice(count, limit, replace=False)
    return values(np.unique(np.concatenate([picks, low_at, high_at])))


def encode_in_blocks(values, count, codec, light=None, block=CODE_BLOCK):
    """((count, bytes) uint8 codes, error figures) of covered texels 0 .. count - 1 (``values`` as in
    design_transfer) encoded by ``codec`` block by block.

    The figures are a vertex bake's (blender/bake/bake_job.py: compression_figures): the
    coefficient figures, the shaded ones under (k', 3) ``light`` (None: None), and ``exact``.
    """
    codes = np.empty((count, codec.bytes_per_vertex), dtype=np.uint8)
    k = len(codec.bits)
    squared = np.zeros(k)
    lowest, highest = np.full(k, np.inf), np.full(k, -np.inf)
    max_error = 0.0
    weights = shading_luminance(light, k) if light is not None else None
    peak = shaded_squared = shaded_max = 0.0
    for start, stop in _blocks(count, block):
        part = values(np.arange(start, stop))
        packed = codec.encode(part)
        codes[start:stop] = packed
        error = codec.decode(packed) - part
        squared += np.sum(error * error, axis=0)
        lowest, highest = np.minimum(lowest, part.min(axis=0)), np.maximum(highest, part.max(axis=0))
        max_error = max(max_error, float(np.max(np.abs(error))))
        if weights is not None:
            shaded, shaded_error = part @ weights, error @ weights
            peak = max(peak, float(np.max(np.abs(shaded))))
            shaded_squared += float(np.sum(shaded_error * shaded_error))
            shaded_max = max(shaded_max, float(np.max(np.abs(shaded_error))))
    errors = coefficient_figures(highest - lowest, squared / count, max_error)
    if weights is not None:
        errors.update(shaded_figures(peak, float(np.sqrt(shaded_squared / count)), shaded_max))
    else:
        errors.update({"shaded_rms_percent": None, "shaded_max_percent": None, "shaded_psnr": None})
    errors["exact"] = bool(errors["max_abs_error"] == 0.0)
    return codes, errors


def encode_rgb_in_blocks(values, count, codec, light=None, block=CODE_BLOCK):
    """({stream: (count, bytes) uint8 codes}, RGB error figures or {}) of covered texels 0 .. count - 1
    encoded by an RGBCodec (core/codec/rgb_codecs.py) block by block.

    values : function (positions (m,) int64) -> (m, k, 3) float64 RGB transfer. The figures are the
    vertex RGB codes' (rgb_shaded_errors: the RMS and the largest |E_c decoded - E_c float| over the
    texels and channels, in % of the mean |E_c|) gathered as sums and extremes; {} without a light.
    """
    codes = {s: np.empty((count, codec.stream_bytes(s)), dtype=np.uint8) for s in codec.codecs}
    squared = largest = magnitude = 0.0
    for start, stop in _blocks(count, block):
        part = values(np.arange(start, stop))
        packed = codec.encode(part)
        for stream, rows in packed.items():
            codes[stream][start:stop] = rows
        if light is not None:
            rows = np.asarray(light, dtype=np.float64)[:part.shape[1]]
            e = np.einsum("ekc,kc->ec", part, rows)
            error = np.einsum("ekc,kc->ec", codec.decode(packed), rows) - e
            squared += float(np.sum(error * error))
            largest = max(largest, float(np.abs(error).max()))
            magnitude += float(np.abs(e).sum())
    if light is None or count == 0:
        return codes, {}
    mean = magnitude / (3 * count)
    scale = 100.0 / mean if mean > 0 else 0.0
    return codes, {"rgb_shaded_rms_percent": float(np.sqrt(squared / (3 * count))) * scale,
                   "rgb_shaded_max_percent": largest * scale}

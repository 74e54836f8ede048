"""Compressing RGB transfer (direct + bounces per channel): Ko & Ko's three options. No bpy use.

Ko & Ko, "Generalize to Interreflections": "Use 3x48 or 3x32 bits per sample, or pack a
5,6,5 color with one of the 48 bit PRT methods." The three (RGB_CODECS), for (e, k, 3)
transfer T_c:

=========  =====  =========================================================================
codec      bytes  streams (docs/INTERFACE.md: SHPRT_Q<stream><j> INT, glTF _SHPRT_Q<stream><j>)
=========  =====  =========================================================================
3x48       18     R, G, B: each channel its own 48-bit codec (M2, M3 or auto48), 6 bytes
3x32       12     R, G, B: each channel its own 32-bit codec (M4 or auto32), 4 bytes
48+565     8      M: one 48-bit codec of the channel mean T_m = (T_R + T_G + T_B) / 3, then
                  three more fields of 5, 6, 5 bits: a colour s with T_c ~ s_c * decode(T_m)
=========  =====  =========================================================================

Each stream is one bit stream, fields most significant bit first, as the direct codes
are (core/codec/bit_packing.py); the M stream's fields are the base's then the colour's.

Which method each channel gets (:func:`channel_settings`): the RGB codec sets the bits, the
bake's ``--method`` the design at that size. A method of the codec's size is kept (M2 or M3
for 48 bits, M4 for 32); any other fixed method becomes M2 (48) or M4 (32) with the same
quantizer kind; ``auto`` becomes ``auto`` with the codec's budget (48 or 32), whatever its
own ``--budget``.

The colour of '48+565' is fitted to the *decoded* base, by least squares over the
coefficients against the float T_c, so that it also absorbs part of the base's
quantization error: the closest that base can be scaled to the RGB float transfer. Each
channel's scale is quantized with a mid-rise quantizer (core/codec/quantizers.py) over its
range on the mesh, designed once and kept like the codecs' levels.

reference/rgb_codecs_reference.py is the slow twin (one vertex at a time, bit strings).
"""

import numpy as np

from .bit_packing import byte_count, pack_columns, unpack_columns
from .compression import (DEFAULT_RGB_CODEC, METHOD_BITS, RGB_CODECS, CompressionSettings, check_transfer,
                          codec_from_metadata)
from .quantizers import Quantizer, uniform_quantizer

#: The name the measurements used for the list (RGB_CODECS is defined with the other lists,
#: in compression.py; the default, 3x48: docs/NOTES-bounces.md, under 1% shaded error everywhere
#: measured, below a 256-ray bake's Monte Carlo noise).
RGB_SCHEMES = RGB_CODECS
#: One line per codec for the command line's help and the panel's tooltips.
RGB_CODEC_DESCRIPTIONS = {
    "3x48": "each channel its own 48-bit method (18 bytes a vertex)",
    "3x32": "each channel its own 32-bit method (12 bytes a vertex)",
    "48+565": "a 48-bit method of the channel mean and a 5,6,5 colour (8 bytes a vertex)",
}
#: Bits of each channel's (or the base's) method.
CHANNEL_BITS = {"3x48": 48, "3x32": 32, "48+565": 48}
#: The streams of each codec, in order: one per channel, or the mean's ('M') with its colour.
STREAMS = {"3x48": ("R", "G", "B"), "3x32": ("R", "G", "B"), "48+565": ("M",)}
#: Bits of the colour's R, G, B scale in '48+565' (green, where the eye is most sensitive, gets 6).
COLOUR_BITS = (5, 6, 5)
#: The fixed method of each size when the bake's method has another size.
FIXED_METHOD_OF_BITS = {48: "M2", 32: "M4"}


def check_rgb_codec(name):
    if name not in RGB_CODECS:
        raise ValueError(f"the RGB codec must be one of {', '.join(RGB_CODECS)}, got {name!r}")
    return name


def channel_settings(compression, rgb_codec):
    """The CompressionSettings of each channel (or of the mean) under ``rgb_codec`` for a bake's
    quantized ``compression`` (see the module docstring)."""
    bits = CHANNEL_BITS[check_rgb_codec(rgb_codec)]
    if compression.method == "float":
        raise ValueError("RGB codes need a quantized method; 'float' keeps the RGB transfer as floats only")
    if compression.method == "auto":
        return CompressionSettings("auto", compression.quantizer, bits, compression.objective)
    method = compression.method
    if method not in METHOD_BITS or sum(METHOD_BITS[method]) != bits:
        method = FIXED_METHOD_OF_BITS[bits]
    return CompressionSettings(method, compression.quantizer, bits, compression.objective)


def check_rgb_transfer(transfer_rgb):
    t = np.asarray(transfer_rgb, dtype=np.float64)
    if t.ndim != 3 or t.shape[2] != 3:
        raise ValueError(f"RGB transfer must be (n, k, 3), got {t.shape}")
    check_transfer(t.reshape(t.shape[0], 3 * t.shape[1]))
    return t


def fit_colour(transfer_rgb, base):
    """(e, 3) least-squares scales s_c minimising sum_k (s_c base_k - T_k,c)^2 per vertex; 1 where the
    base is zero (any scale gives the same, zero, result)."""
    norm = np.einsum("ek,ek->e", base, base)
    scales = np.einsum("ekc,ek->ec", transfer_rgb, base) / np.where(norm > 0, norm, 1.0)[:, None]
    scales[norm <= 0] = 1.0
    return scales


class RGBCodec:
    """A mesh's RGB transfer compression: its streams' codecs and (48+565) the colour's quantizers.

    codecs : {stream: Codec} (R, G, B, or M: the mean's base); colour : list of 3 Quantizer or None.
    """

    def __init__(self, name, codecs, colour=None):
        self.name, self.codecs, self.colour = check_rgb_codec(name), dict(codecs), colour
        if list(self.codecs) != list(STREAMS[name]) or (colour is None) != (name != "48+565"):
            raise ValueError(f"RGB codec {name} has streams {STREAMS[name]}, got {list(self.codecs)}")

    def stream_bits(self, stream):
        """Field widths of one stream (the base's then, for M, the colour's)."""
        bits = list(self.codecs[stream].bits)
        return bits + list(COLOUR_BITS) if stream == "M" else bits

    def stream_bytes(self, stream):
        return byte_count(self.stream_bits(stream))

    @property
    def bytes_per_vertex(self):
        return sum(self.stream_bytes(s) for s in self.codecs)

    def encode(self, transfer_rgb):
        """{stream: (e, bytes) uint8 packed codes} of (e, k, 3) RGB transfer."""
        t = check_rgb_transfer(transfer_rgb)
        if self.colour is None:
            return {s: self.codecs[s].encode(np.ascontiguousarray(t[:, :, c])) for c, s in enumerate(self.codecs)}
        base_codec = self.codecs["M"]
        columns = _code_columns(base_codec, t.mean(axis=2))
        base = _decode_columns(base_codec, columns)
        scales = fit_colour(t, base)
        colour = np.stack([q.encode(scales[:, c]) for c, q in enumerate(self.colour)])
        return {"M": pack_columns(np.concatenate([columns, colour]), self.stream_bits("M"))}

    def decode(self, streams):
        """(e, k, 3) float64 RGB transfer from {stream: (e, bytes) uint8} codes."""
        if self.colour is None:
            return np.stack([self.codecs[s].decode(streams[s]) for s in self.codecs], axis=2)
        base_codec = self.codecs["M"]
        columns = unpack_columns(streams["M"], self.stream_bits("M"))
        k = len(base_codec.bits)
        base = _decode_columns(base_codec, columns[:k])
        scales = np.stack([q.levels[columns[k + c]] for c, q in enumerate(self.colour)], axis=1)
        return base[:, :, None] * scales[:, None, :]

    def as_metadata(self):
        """JSON-ready layout: the codec's name, each stream's bits and codec, the colour's quantizers."""
        data = {"rgb_codec": self.name, "bytes_per_vertex": self.bytes_per_vertex,
                "streams": {s: dict(self.codecs[s].as_metadata(), stream_bits=self.stream_bits(s),
                                    bytes=self.stream_bytes(s)) for s in self.codecs}}
        if self.colour is not None:
            # The colour fields follow the base's in stream M; scale_c = bias + step * p (mid-rise).
            data["colour"] = {"bits": list(COLOUR_BITS), "levels": [q.levels.tolist() for q in self.colour],
                              "bias": [float(q.bias) for q in self.colour],
                              "step": [float(q.step) for q in self.colour],
                              "quantizers": [q.kind for q in self.colour]}
        return data


def _code_columns(codec, transfer):
    columns = np.ascontiguousarray(check_transfer(transfer, len(codec.bits)).T)
    return np.stack([q.encode(columns[k]) for k, q in enumerate(codec.quantizers)]).astype(np.uint32)


def _decode_columns(codec, columns):
    return np.ascontiguousarray(np.stack([q.levels[columns[k]] for k, q in enumerate(codec.quantizers)], axis=1))


def design_rgb_codec(transfer_rgb, rgb_codec=DEFAULT_RGB_CODEC, compression=None, light=None):
    """The RGBCodec of one mesh's (e, bands**2, 3) RGB transfer (bands <= 3).

    compression : the bake's quantized CompressionSettings (default M2): each stream's method
    follows from it (:func:`channel_settings`). light : optional (bands**2, 3), for the
    automatic allocation's 'shading' objective."""
    t = check_rgb_transfer(transfer_rgb)
    settings = channel_settings(compression or CompressionSettings("M2"), rgb_codec)
    if rgb_codec != "48+565":
        return RGBCodec(rgb_codec, {s: settings.design(np.ascontiguousarray(t[:, :, c]), light)
                                    for c, s in enumerate(STREAMS[rgb_codec])})
    base_codec = settings.design(t.mean(axis=2), light)
    scales = fit_colour(t, base_codec.decode(base_codec.encode(t.mean(axis=2))))
    colour = [uniform_quantizer(scales[:, c], COLOUR_BITS[c], "midrise") for c in range(3)]
    return RGBCodec(rgb_codec, {"M": base_codec}, colour)


def rgb_codec_from_metadata(data):
    """Rebuild an RGBCodec from :meth:`RGBCodec.as_metadata` (the mesh's stored description)."""
    codecs = {s: codec_from_metadata(d) for s, d in data["streams"].items()}
    colour = None
    if "colour" in data:
        c = data["colour"]
        colour = [Quantizer(b, levels, kind, bias, step) for b, levels, kind, bias, step in
                  zip(c["bits"], c["levels"], c["quantizers"], c["bias"], c["step"])]
    return RGBCodec(data["rgb_codec"], codecs, colour)


def encode_rgb(transfer_rgb, scheme, compression=None):
    """(bytes per vertex, (e, k, 3) decoded transfer) of RGB transfer (e, k, 3) under ``scheme``
    (the measurements' entry point: design, encode and decode in one)."""
    codec = design_rgb_codec(transfer_rgb, scheme, compression)
    return codec.bytes_per_vertex, codec.decode(codec.encode(transfer_rgb))


def quantize_uniform(values, bits):
    """(values rounded to 2**bits mid-rise levels over their own range, levels (2**bits,))."""
    q = uniform_quantizer(np.asarray(values, dtype=np.float64), bits, "midrise")
    return q.decode(q.encode(values)), q.levels


def rgb_shaded_error(original, decoded, light):
    """RMS of E_c = sum_k L_k,c T_k,c, decoded against float, over vertices and channels, in % of
    the mean E (light (k, 3))."""
    light = np.asarray(light, dtype=np.float64)[:original.shape[1]]
    e = np.einsum("ekc,kc->ec", original, light)
    e_hat = np.einsum("ekc,kc->ec", decoded, light)
    return 100.0 * float(np.sqrt(np.mean((e_hat - e) ** 2))) / float(np.abs(e).mean())


def rgb_shaded_errors(original, decoded, light):
    """{'rgb_shaded_rms_percent', 'rgb_shaded_max_percent'}: E_c decoded against float, in % of the
    mean E (light (k, 3)); the report's and the metadata's figures of the RGB codes."""
    light = np.asarray(light, dtype=np.float64)[:original.shape[1]]
    e = np.einsum("ekc,kc->ec", original, light)
    e_hat = np.einsum("ekc,kc->ec", decoded, light)
    mean = float(np.abs(e).mean())
    scale = 100.0 / mean if mean > 0 else 0.0
    return {"rgb_shaded_rms_percent": float(np.sqrt(np.mean((e_hat - e) ** 2))) * scale,
            "rgb_shaded_max_percent": float(np.abs(e_hat - e).max()) * scale}

"""The RGB codecs (core/codec/rgb_codecs.py) one vertex at a time, fields as bit strings. No bpy use.

The slow, obvious twin of RGBCodec.encode / decode: per vertex and coefficient a code is
the nearest level (uniform kinds as Ko & Ko round, floor((x - low) / step + 1/2), clamped),
the codes are written as '0'/'1' text most significant bit first and cut into bytes; the
48+565 colour is the least-squares scale sum_k T_k,c b_k / sum_k b_k^2 written as plain sums.
"""

import math

import numpy as np

from ..core.codec.rgb_codecs import COLOUR_BITS, STREAMS


def _code(quantizer, x):
    levels = quantizer.levels
    top = len(levels) - 1
    if top == 0 or (quantizer.kind != "lloyd-max" and not quantizer.step):
        return 0
    if quantizer.kind != "lloyd-max":
        origin = levels[0] if quantizer.kind == "midrise" else quantizer.bias
        return min(top, max(0, math.floor((x - origin) / quantizer.step + 0.5)))
    # Nearest level; a value on a midpoint goes up (the fast path's thresholds are <= x).
    best = 0
    for i in range(1, top + 1):
        if x >= 0.5 * (levels[i - 1] + levels[i]):
            best = i
    return best


def _bit_text(codes, bits):
    return "".join(format(int(c), f"0{b}b") if b else "" for c, b in zip(codes, bits))


def _to_bytes(text):
    text += "0" * (-len(text) % 8)
    return [int(text[i:i + 8], 2) for i in range(0, len(text), 8)]


def _fields(byte_values, bits):
    text = "".join(format(int(b), "08b") for b in byte_values)
    out, at = [], 0
    for b in bits:
        out.append(int(text[at:at + b], 2) if b else 0)
        at += b
    return out


def encode_reference(codec, transfer_rgb):
    """{stream: (e, bytes) uint8} as RGBCodec.encode gives, one vertex at a time."""
    t = np.asarray(transfer_rgb, dtype=np.float64)
    e, k, _ = t.shape
    out = {s: np.zeros((e, codec.stream_bytes(s)), dtype=np.uint8) for s in STREAMS[codec.name]}
    for v in range(e):
        for c, stream in enumerate(STREAMS[codec.name]):
            base_codec = codec.codecs[stream]
            values = [t[v, j, c] if stream != "M" else (t[v, j, 0] + t[v, j, 1] + t[v, j, 2]) / 3.0
                      for j in range(k)]
            codes = [_code(q, x) for q, x in zip(base_codec.quantizers, values)]
            if stream == "M":
                base = [base_codec.quantizers[j].levels[codes[j]] for j in range(k)]
                norm = sum(b * b for b in base)
                for ch in range(3):
                    scale = sum(t[v, j, ch] * base[j] for j in range(k)) / norm if norm > 0 else 1.0
                    codes.append(_code(codec.colour[ch], scale))
            out[stream][v] = _to_bytes(_bit_text(codes, codec.stream_bits(stream)))
    return out


def decode_reference(codec, streams):
    """(e, k, 3) float64 as RGBCodec.decode gives, one vertex at a time."""
    first = next(iter(streams.values()))
    k = len(next(iter(codec.codecs.values())).bits)
    out = np.zeros((first.shape[0], k, 3))
    for v in range(first.shape[0]):
        for c, stream in enumerate(STREAMS[codec.name]):
            fields = _fields(streams[stream][v], codec.stream_bits(stream))
            base = [codec.codecs[stream].quantizers[j].levels[fields[j]] for j in range(k)]
            if stream != "M":
                out[v, :, c] = base
                continue
            for ch in range(3):
                scale = codec.colour[ch].levels[fields[k + ch]]
                out[v, :, ch] = [b * scale for b in base]
    return out


__all__ = ["encode_reference", "decode_reference", "COLOUR_BITS"]

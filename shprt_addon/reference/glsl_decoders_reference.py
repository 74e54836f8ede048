"""The generated GLSL decoders run in numpy: the same expression trees, the same float32
or uint32 operations in the same order. No bpy use.

There is no GPU in the tests, so they check a decoder's arithmetic here:
:func:`evaluate` is the numpy twin of :func:`shprt_addon.core.codec.glsl_decoders.to_glsl`
(one operation for each GLSL operation it prints) and :func:`decode_numpy` the twin of a
whole generated ``shprt_decode``.
"""

import numpy as np

from ..core.codec.glsl_decoders import (COEFFICIENTS, colour_segments, decoder_layout, field_expression,
                                        field_segments, rgb_stream_layouts)


def evaluate(tree, packed, variant):
    """numpy value of an expression tree for (n, >= bytes) uint8 codes, the GLSL's
    arithmetic: float32 for the float variant (bytes as floats 0..255), uint32 for int."""
    packed = np.asarray(packed, dtype=np.uint8)
    dtype = np.float32 if variant == "float" else np.uint32
    op = tree[0]
    if op == "byte":
        return packed[:, tree[1]].astype(dtype)
    if op == "zero":
        return np.zeros(packed.shape[0], dtype=dtype)
    x = evaluate(tree[1], packed, variant)
    if op == "mul":
        return x * np.float32(tree[2])
    if op == "floor":
        return np.floor(x)
    if op == "fract":                                  # GLSL: fract(x) = x - floor(x)
        return x - np.floor(x)
    if op == "add":
        return x + evaluate(tree[2], packed, variant)
    if op == "shr":
        return x >> np.uint32(tree[2])
    if op == "shl":
        return x << np.uint32(tree[2])
    if op == "and":
        return x & np.uint32(tree[2])
    if op == "or":
        return x | evaluate(tree[2], packed, variant)
    raise ValueError(f"unknown expression node {op!r}")


def decode_numpy(source, packed, uniforms, variant="float", decode="arithmetic"):
    """(n, 9) float32 coefficients as the generated shader computes them, from (n, bytes) uint8
    codes and glsl_decoders.uniform_values: the same trees, the same sums."""
    layout = decoder_layout(source, decode)
    packed = np.asarray(packed, dtype=np.uint8)
    bias = np.asarray(uniforms.get("shprt_bias", [0.0] * COEFFICIENTS), dtype=np.float32)
    step = np.asarray(uniforms.get("shprt_step", [0.0] * COEFFICIENTS), dtype=np.float32)
    levels = np.asarray(uniforms.get("shprt_levels", []), dtype=np.float32)
    out = np.zeros((packed.shape[0], COEFFICIENTS), dtype=np.float32)
    for k, (segments, offset) in enumerate(zip(field_segments(layout.bits), layout.level_offsets)):
        p = evaluate(field_expression(segments, variant), packed, variant)
        if offset is None:
            out[:, k] = bias[k] + step[k] * p.astype(np.float32)
        else:
            out[:, k] = levels[offset + p.astype(np.int64)]
    return out


def decode_rgb_numpy(source, streams, uniforms, variant="float", decode="arithmetic"):
    """(n, 9, 3) float32 as the generated shprt_decode_rgb computes it, from {stream: (n, >= bytes) uint8}
    codes and glsl_decoders.rgb_uniform_values: each stream decoded as decode_numpy does with its own
    uniforms, and 48+565's colour s_c = bias_c + step_c * p_c (float32), t_k,c = t_k * s_c."""
    data = source if isinstance(source, dict) else source.as_metadata()
    decoded = {}
    for stream, _layout, _count in rgb_stream_layouts(data, decode):
        own = {name[:-len(stream) - 1]: v for name, v in uniforms.items() if name.endswith(f"_{stream}")}
        decoded[stream] = decode_numpy(data["streams"][stream], streams[stream], own, variant, decode)
    if "colour" not in data:
        return np.stack([decoded[s] for s in ("R", "G", "B")], axis=2)
    bias = np.asarray(uniforms["shprt_colour_bias"], dtype=np.float32)
    step = np.asarray(uniforms["shprt_colour_step"], dtype=np.float32)
    packed = np.asarray(streams["M"], dtype=np.uint8)
    scales = np.stack([bias[c] + step[c] * evaluate(field_expression(pieces, variant), packed, variant).astype(np.float32)
                       for c, pieces in enumerate(colour_segments(data))], axis=1)
    return decoded["M"][:, :, None] * scales[:, None, :]

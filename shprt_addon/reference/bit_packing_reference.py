"""Slow reference for :func:`shprt_addon.core.codec.bit_packing.pack_fields`. No bpy use."""

import numpy as np


def pack_fields_reference(codes, bits):
    """The slow, obvious packer: a string of '0'/'1' per vertex, cut into bytes."""
    out = []
    for row in np.asarray(codes, dtype=np.int64):
        stream = "".join(format(int(c), f"0{int(b)}b") if b else "" for c, b in zip(row, bits))
        stream += "0" * (-len(stream) % 8)
        out.append([int(stream[i:i + 8], 2) for i in range(0, len(stream), 8)])
    return np.array(out, dtype=np.uint8).reshape(len(out), -1)

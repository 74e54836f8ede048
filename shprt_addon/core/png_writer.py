"""A minimal 8-bit RGB / RGBA PNG writer, so previews and texel maps need neither PIL nor bpy. No bpy use."""

import struct
import zlib

import numpy as np


def _chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def encode_png(rgb):
    """PNG file bytes of an (h, w, 3) or (h, w, 4) uint8 image whose row 0 is the TOP (RGBA: colour
    type 6, straight alpha; every byte is stored exactly)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] not in (3, 4):
        raise ValueError(f"encode_png needs (h, w, 3) or (h, w, 4) uint8, got shape {rgb.shape}")
    h, w, channels = rgb.shape
    rows = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * channels)], axis=1)
    header = struct.pack(">IIBBBBB", w, h, 8, 2 if channels == 3 else 6, 0, 0, 0)   # 8-bit truecolour (+alpha)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + _chunk(b"IEND", b""))


def write_png(path, rgb):
    """Write an (h, w, 3) uint8 image (row 0 at the top) to ``path``."""
    with open(path, "wb") as f:
        f.write(encode_png(rgb))


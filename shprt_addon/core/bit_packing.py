"""Packing per-coefficient codes into bytes, most significant bit first. No bpy use.

interface.md: the fields p0 ... p8 (one per coefficient, widths ``bits``) are written
one after another, most significant bit first, into bytes b0, b1, ...; unused
trailing bits and bytes are 0. The stream is carried in 64-bit big-endian words,
so a field is split only where it crosses a word boundary.
"""

import numpy as np


def field_offsets(bits):
    """(k,) int: each field's first bit, counted from the stream's most significant bit."""
    bits = [int(b) for b in bits]
    return np.concatenate([[0], np.cumsum(bits)[:-1]]).astype(np.int64) if bits else np.zeros(0, np.int64)


def byte_count(bits):
    """Bytes a vertex needs: ceil(sum(bits) / 8)."""
    return -(-int(sum(int(b) for b in bits)) // 8)


def check_codes(codes, bits):
    codes = np.asarray(codes)
    if codes.ndim != 2 or codes.shape[1] != len(bits):
        raise ValueError(f"codes must be (n, {len(bits)}), got {codes.shape}")
    for k, b in enumerate(bits):
        if b < 0 or b > 32:
            raise ValueError(f"field {k} has {b} bits; 0 to 32 are supported")
        if codes.shape[0] and int(codes[:, k].max()) >= (1 << int(b)):
            raise ValueError(f"field {k}: a code does not fit in {b} bits")
        # A negative code would wrap to 2^64 - 1 ... in uint64 and spill into the other fields.
        if codes.shape[0] and int(codes[:, k].min()) < 0:
            raise ValueError(f"field {k}: a code is negative")
    return codes.astype(np.uint64)


def pack_fields(codes, bits):
    """(n, byte_count(bits)) uint8 of (n, k) codes, fields MSB-first in order."""
    codes = check_codes(codes, bits)
    n, total = codes.shape[0], int(sum(bits))
    words = np.zeros((n, max(1, -(-total // 64))), dtype=np.uint64)
    for k, (offset, width) in enumerate(zip(field_offsets(bits), bits)):
        width = int(width)
        if width == 0:
            continue
        end = int(offset) + width                          # one past the field's last bit
        first, last = int(offset) // 64, (end - 1) // 64
        value = codes[:, k]
        if first == last:
            words[:, first] |= value << np.uint64(64 * (first + 1) - end)
        else:                                              # split across two words
            low_bits = end - 64 * last
            words[:, first] |= value >> np.uint64(low_bits)
            words[:, last] |= (value & np.uint64((1 << low_bits) - 1)) << np.uint64(64 - low_bits)
    stream = words.astype(">u8").view(np.uint8).reshape(n, -1)
    return np.ascontiguousarray(stream[:, :byte_count(bits)])


def unpack_fields(packed, bits):
    """(n, k) uint32 codes from (n, >= byte_count(bits)) uint8, the inverse of :func:`pack_fields`."""
    packed = np.asarray(packed, dtype=np.uint8)
    n, total = packed.shape[0], int(sum(bits))
    word_count = max(1, -(-total // 64))
    padded = np.zeros((n, 8 * word_count), dtype=np.uint8)
    used = min(packed.shape[1], 8 * word_count)
    padded[:, :used] = packed[:, :used]
    words = padded.view(">u8").astype(np.uint64)
    codes = np.zeros((n, len(bits)), dtype=np.uint32)
    for k, (offset, width) in enumerate(zip(field_offsets(bits), bits)):
        width = int(width)
        if width == 0:
            continue
        end = int(offset) + width
        first, last = int(offset) // 64, (end - 1) // 64
        mask = np.uint64((1 << width) - 1)
        if first == last:
            codes[:, k] = (words[:, first] >> np.uint64(64 * (first + 1) - end)) & mask
        else:
            low_bits = end - 64 * last
            high = words[:, first] << np.uint64(low_bits)
            low = words[:, last] >> np.uint64(64 - low_bits)
            codes[:, k] = (high | low) & mask
    return codes


def pack_fields_reference(codes, bits):
    """The slow, obvious packer: a string of '0'/'1' per vertex, cut into bytes."""
    out = []
    for row in np.asarray(codes, dtype=np.int64):
        stream = "".join(format(int(c), f"0{int(b)}b") if b else "" for c, b in zip(row, bits))
        stream += "0" * (-len(stream) % 8)
        out.append([int(stream[i:i + 8], 2) for i in range(0, len(stream), 8)])
    return np.array(out, dtype=np.uint8).reshape(len(out), -1)

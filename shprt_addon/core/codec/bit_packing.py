"""Packing per-coefficient codes into bytes, most significant bit first. No bpy use.

docs/INTERFACE.md: the fields p0 ... p8 (one per coefficient, widths ``bits``) are written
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


def _check_columns(columns, bits):
    """Refuse bad codes in (k, n) columns (one reduction per field, on contiguous rows where possible)."""
    for k, b in enumerate(bits):
        if b < 0 or b > 32:
            raise ValueError(f"field {k} has {b} bits; 0 to 32 are supported")
    if columns.shape[1] == 0:
        return
    highs, lows = columns.max(axis=1), columns.min(axis=1)
    for k, b in enumerate(bits):
        if int(highs[k]) >= (1 << int(b)):
            raise ValueError(f"field {k}: a code does not fit in {b} bits")
        # A negative code would wrap to 2^64 - 1 ... in uint64 and spill into the other fields.
        if int(lows[k]) < 0:
            raise ValueError(f"field {k}: a code is negative")


def pack_fields(codes, bits):
    """(n, byte_count(bits)) uint8 of (n, k) codes, fields MSB-first in order."""
    codes = np.asarray(codes)
    if codes.ndim != 2 or codes.shape[1] != len(bits):
        raise ValueError(f"codes must be (n, {len(bits)}), got {codes.shape}")
    return pack_columns(codes.T, bits)


def pack_columns(columns, bits):
    """:func:`pack_fields` of codes given as (k, n) columns (one row per field, the codecs' layout).

    Fields are OR-ed into (words, n) rows of uint64, so every operation runs over
    contiguous memory; the rows are then interleaved into big-endian bytes once.
    """
    columns = np.asarray(columns)
    if columns.ndim != 2 or columns.shape[0] != len(bits):
        raise ValueError(f"code columns must be ({len(bits)}, n), got {columns.shape}")
    _check_columns(columns, bits)
    n, total = columns.shape[1], int(sum(bits))
    words = np.zeros((max(1, -(-total // 64)), n), dtype=np.uint64)
    value = np.empty(n, dtype=np.uint64)
    for k, (offset, width) in enumerate(zip(field_offsets(bits), bits)):
        width = int(width)
        if width == 0:
            continue
        end = int(offset) + width                          # one past the field's last bit
        first, last = int(offset) // 64, (end - 1) // 64
        value[...] = columns[k]
        if first == last:
            value <<= np.uint64(64 * (first + 1) - end)
            words[first] |= value
        else:                                              # split across two words
            low_bits = end - 64 * last
            words[first] |= value >> np.uint64(low_bits)
            value &= np.uint64((1 << low_bits) - 1)
            value <<= np.uint64(64 - low_bits)
            words[last] |= value
    stream = words.T.astype(">u8", order="C").view(np.uint8).reshape(n, 8 * words.shape[0])   # n may be 0
    return np.ascontiguousarray(stream[:, :byte_count(bits)])


def unpack_fields(packed, bits):
    """(n, k) uint32 codes from (n, >= byte_count(bits)) uint8, the inverse of :func:`pack_fields`."""
    return np.ascontiguousarray(unpack_columns(packed, bits).T)


def unpack_columns(packed, bits):
    """(k, n) uint32 code columns from (n, >= byte_count(bits)) uint8 (the inverse of :func:`pack_columns`)."""
    packed = np.asarray(packed, dtype=np.uint8)
    n, total = packed.shape[0], int(sum(bits))
    word_count = max(1, -(-total // 64))
    padded = np.zeros((n, 8 * word_count), dtype=np.uint8)
    used = min(packed.shape[1], 8 * word_count)
    padded[:, :used] = packed[:, :used]
    words = np.ascontiguousarray(padded.view(">u8").astype(np.uint64).T)      # (words, n)
    columns = np.zeros((len(bits), n), dtype=np.uint32)
    value = np.empty(n, dtype=np.uint64)
    for k, (offset, width) in enumerate(zip(field_offsets(bits), bits)):
        width = int(width)
        if width == 0:
            continue
        end = int(offset) + width
        first, last = int(offset) // 64, (end - 1) // 64
        if first == last:
            np.right_shift(words[first], np.uint64(64 * (first + 1) - end), out=value)
        else:
            low_bits = end - 64 * last
            np.left_shift(words[first], np.uint64(low_bits), out=value)
            value |= words[last] >> np.uint64(64 - low_bits)
        value &= np.uint64((1 << width) - 1)
        columns[k] = value
    return columns

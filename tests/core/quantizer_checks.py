"""Helpers for the quantizer and compression tests: error bounds written out independently of the code.

Imported by tests/core/test_quantizers.py and test_compression.py (pytest puts this
folder on sys.path). No bpy use.
"""

import numpy as np

#: The scale-bias arithmetic ((x - bias) / step, bias + step * i) and the midpoint
#: thresholds each round by about an ulp of the values' magnitude; 8 ulps covers
#: encode and decode together. It matters only for columns whose range is a few
#: ulps of their magnitude (0.5 + 1e-12 u); elsewhere it is ~1e-10 of a 16-bit step.
ROUNDING_ULPS = 8


def rounding_slack(low, high):
    """Float64 slack of a bound on values in [low, high]: ROUNDING_ULPS ulps of the larger magnitude."""
    return ROUNDING_ULPS * float(np.spacing(max(abs(low), abs(high), np.finfo(float).tiny)))


def uniform_step(low, high, bits, kind):
    """Ko & Ko's step, from the range alone: mid-rise (high - low) / (2^b - 1), mid-tread (high - low) / 2^b."""
    if bits == 0:
        return high - low                 # one level, at the middle: |error| <= (high - low) / 2
    return (high - low) / ((1 << bits) - 1 if kind == "midrise" else 1 << bits)


def nearest_level_bound(levels, low, high):
    """Largest distance from any x in [low, high] to the nearest of ``levels`` (sorted): half the widest gap
    between adjacent levels, or the distance from an end level to its end of the range."""
    levels = np.asarray(levels, dtype=np.float64)
    gaps = np.diff(levels)
    return max(levels[0] - low, high - levels[-1], float(gaps.max()) / 2 if gaps.size else 0.0)


def quantizer_bound(quantizer, low, high):
    """|decode(encode(x)) - x| bound of one quantizer over [low, high]: step / 2 for the uniform kinds
    (step from the range, not from the quantizer), the nearest-level bound for Lloyd-Max."""
    if quantizer.kind in ("midrise", "midtread"):
        return uniform_step(low, high, quantizer.bits, quantizer.kind) / 2
    return nearest_level_bound(quantizer.levels, low, high)


def mse(quantizer, values):
    error = quantizer.decode(quantizer.encode(values)) - values
    return float(np.mean(error * error))

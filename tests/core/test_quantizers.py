"""Scalar quantizers (mid-rise, mid-tread, Lloyd-Max) and the bit packer: bounds, exact cases, refusals.

Ko and Ko 2008, "Scalar Quantizer and Scale-Bias", "Mid-rise vs. Mid-thread" and
"Lloyd-Max Iteration"; docs/INTERFACE.md for the bit layout.
"""

import math

import numpy as np
import pytest

from quantizer_checks import mse, nearest_level_bound, rounding_slack, uniform_step
from shprt_addon.core.codec.bit_packing import byte_count, pack_fields, unpack_fields
from shprt_addon.core.codec.lloyd_max import lloyd_max_quantizer
from shprt_addon.core.codec.quantizers import (MAX_FIELD_BITS, QUANTIZER_KINDS, ThresholdBuckets,
                                                uniform_quantizer, value_range)
from shprt_addon.reference.bit_packing_reference import pack_fields_reference

KINDS = list(QUANTIZER_KINDS)


def _distributions():
    """Named (n,) value sets: spread, peaked, skewed, offset and nearly constant."""
    rng = np.random.default_rng(7)
    skewed = np.zeros(2000)
    skewed[rng.choice(2000, 5, replace=False)] = 1e6
    return {
        "uniform": rng.uniform(-0.3, 0.9, 3000),
        "normal": rng.normal(0.2, 0.1, 3000),
        "laplace": rng.laplace(0.0, 0.05, 3000),
        "bimodal": np.concatenate([rng.normal(-1, 0.05, 1500), rng.normal(2, 0.3, 1500)]),
        "skewed_1e6": skewed,
        "offset_1e3": 1e3 + 1e-3 * rng.random(3000),
        "near_constant_1e-12": 0.5 + 1e-12 * rng.random(3000),
    }


DISTRIBUTIONS = _distributions()

#: The mid-tread gain on uniformly spread values is 20 log10(2^b / (2^b - 1)) dB when
#: the error is uniform over a bin. 100,001 evenly spaced values put at least 390 of
#: them in each of 256 bins; the gain then matches to 1e-3 dB.
EVEN_VALUES = 100_001
GAIN_TOLERANCE_DB = 1e-3

#: Lloyd-Max on peaked (Laplacian) values at 4 bits beats the best uniform quantizer by
#: about 2.5 dB here (16 levels packed near the peak); 1 dB is a floor well below it
#: that a Lloyd-Max that stopped at its uniform start would fail.
LAPLACE_GAIN_DB = 1.0

#: A Lloyd-Max iteration is accepted only when it lowers the MSE, so the result is at
#: most its starts' MSE; the two MSEs are computed by different sums (prefix sums in
#: the design, a direct mean here), which agree to about 1e-9 relative.
MSE_RELATIVE_SLACK = 1e-9


# --------------------------------------------------------------------------- uniform

@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", sorted(DISTRIBUTIONS))
@pytest.mark.parametrize("bits", [0, 1, 2, 3, 4, 6, 8, 12, 16])
def test_uniform_error_is_within_half_a_step(kind, name, bits):
    """Every value decodes within step / 2 of itself, the step written out from the range (mid-rise
    (high - low) / (2^b - 1), mid-tread (high - low) / 2^b; 0 bits: the middle of the range)."""
    values = DISTRIBUTIONS[name]
    low, high = values.min(), values.max()
    q = uniform_quantizer(values, bits, kind)
    assert q.bits == bits and q.levels.shape == (1 << bits,)
    error = np.abs(q.decode(q.encode(values)) - values)
    assert error.max() <= uniform_step(low, high, bits, kind) / 2 + rounding_slack(low, high)


@pytest.mark.parametrize("bits", [1, 2, 4, 8, 16])
def test_midrise_reconstructs_the_range_ends_exactly(bits):
    """Mid-rise's first and last levels are the range ends, so the extremes (Ko & Ko's "DC level")
    decode exactly, bit for bit; mid-tread's are half a step inside, so they do not."""
    values = np.random.default_rng(bits).normal(0.3, 0.2, 500)
    low, high = values.min(), values.max()
    rise = uniform_quantizer(values, bits, "midrise")
    assert rise.decode(rise.encode([low, high])).tolist() == [low, high]
    tread = uniform_quantizer(values, bits, "midtread")
    ends = tread.decode(tread.encode([low, high]))
    half = (high - low) / (1 << bits) / 2
    np.testing.assert_allclose(ends, [low + half, high - half], rtol=0, atol=rounding_slack(low, high))
    assert ends[0] != low and ends[1] != high


@pytest.mark.parametrize("bits", range(1, 9))
def test_midtread_gain_on_evenly_spread_values(bits):
    """On uniformly spread values the error is uniform over a step, MSE = step^2 / 12, so mid-tread's smaller
    step (range / 2^b against range / (2^b - 1)) gains 20 log10(2^b / (2^b - 1)) dB: 0.56 dB at 4 bits."""
    values = np.linspace(-0.4, 1.3, EVEN_VALUES)
    gain = 10 * math.log10(mse(uniform_quantizer(values, bits, "midrise"), values)
                           / mse(uniform_quantizer(values, bits, "midtread"), values))
    assert gain == pytest.approx(20 * math.log10(2 ** bits / (2 ** bits - 1)), abs=GAIN_TOLERANCE_DB)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("bits", [0, 1, 5, 16])
def test_constant_values_decode_exactly(kind, bits):
    """A coefficient with zero range (every vertex the same value) decodes to that value exactly."""
    values = np.full(40, -0.123456789)
    for q in (uniform_quantizer(values, bits, kind), lloyd_max_quantizer(values, bits)):
        assert np.array_equal(q.decode(q.encode(values)), values)


@pytest.mark.parametrize("kind", KINDS)
def test_skewed_values_keep_their_zeros(kind):
    """Most values 0 and a few 1e6: the step is 1e6 / (levels - 1) or 1e6 / levels, and every error is within
    half of it; mid-rise decodes both the zeros and the 1e6 exactly (range ends)."""
    values = DISTRIBUTIONS["skewed_1e6"]
    q = uniform_quantizer(values, 4, kind)
    decoded = q.decode(q.encode(values))
    assert np.abs(decoded - values).max() <= uniform_step(0.0, 1e6, 4, kind) / 2 + rounding_slack(0.0, 1e6)
    if kind == "midrise":
        assert np.array_equal(decoded, values)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_refused(bad):
    """NaN or Inf anywhere in the values raises ValueError, for both quantizer families: nothing is
    quantized silently (a NaN would otherwise make the whole range NaN)."""
    values = np.linspace(0, 1, 10)
    values[3] = bad
    with pytest.raises(ValueError, match="NaN or Inf"):
        value_range(values)
    with pytest.raises(ValueError, match="NaN or Inf"):
        uniform_quantizer(values, 4)
    with pytest.raises(ValueError, match="NaN or Inf"):
        lloyd_max_quantizer(values, 4)


def test_bad_widths_and_kinds_are_refused():
    """Widths outside 0 .. MAX_FIELD_BITS, an unknown kind and an empty value set raise ValueError."""
    values = np.linspace(0, 1, 10)
    for bits in (-1, MAX_FIELD_BITS + 1):
        with pytest.raises(ValueError, match="bits"):
            uniform_quantizer(values, bits)
        with pytest.raises(ValueError, match="bits"):
            lloyd_max_quantizer(values, bits)
    with pytest.raises(ValueError, match="kind"):
        uniform_quantizer(values, 4, "midriser")
    with pytest.raises(ValueError, match="empty"):
        uniform_quantizer(np.zeros(0), 4)


# --------------------------------------------------------------------------- Lloyd-Max

@pytest.mark.parametrize("name", sorted(DISTRIBUTIONS))
@pytest.mark.parametrize("bits", [0, 1, 2, 4, 6, 8])
def test_lloyd_max_error_is_within_its_level_spacing(name, bits):
    """Lloyd-Max decodes to the nearest level, so every error is at most half the widest gap between adjacent
    levels, or the distance from the lowest (highest) level to the range's low (high) end."""
    values = DISTRIBUTIONS[name]
    low, high = values.min(), values.max()
    q = lloyd_max_quantizer(values, bits)
    assert q.kind == "lloyd-max" and q.levels.shape == (1 << bits,)
    assert np.all(np.diff(q.levels) >= 0)
    error = np.abs(q.decode(q.encode(values)) - values)
    assert error.max() <= nearest_level_bound(q.levels, low, high) + rounding_slack(low, high)


@pytest.mark.parametrize("name", sorted(DISTRIBUTIONS))
@pytest.mark.parametrize("bits", [1, 2, 3, 4, 6, 8])
def test_lloyd_max_is_never_worse_than_its_uniform_starts(name, bits):
    """Two of Lloyd-Max's starts are the mid-rise and mid-tread levels and an iteration is kept only when it
    lowers the MSE, so its MSE (measured directly here) is at most the better uniform quantizer's, for
    offset and nearly constant values too."""
    values = DISTRIBUTIONS[name]
    best_uniform = min(mse(uniform_quantizer(values, bits, kind), values) for kind in KINDS)
    assert mse(lloyd_max_quantizer(values, bits), values) <= best_uniform * (1 + MSE_RELATIVE_SLACK)


@pytest.mark.parametrize("name", sorted(set(DISTRIBUTIONS) - {"skewed_1e6"}))   # 2 distinct values: exact
def test_lloyd_max_tries_the_three_starts_and_reports_the_winner(name):
    """The report holds the final MSE of each start (mid-tread, quantiles, mid-rise) and the winner is the one
    with the least; the returned quantizer's MSE, measured directly, is that winner's MSE (for offset and
    nearly constant values too, where uncentred prefix sums cancel to noise)."""
    values = DISTRIBUTIONS[name]
    q, report = lloyd_max_quantizer(values, 4, return_report=True)
    starts = {"mid-tread", "quantiles", "mid-rise"}
    assert set(report) == starts | {"winner"}
    assert report[report["winner"]] == min(report[s] for s in starts)      # starts may tie
    measured = mse(q, values)
    assert report[report["winner"]] == pytest.approx(measured, rel=MSE_RELATIVE_SLACK, abs=1e-300)


@pytest.mark.parametrize("bits", [1, 2, 4, 8])
def test_lloyd_max_with_few_distinct_values_is_exact(bits):
    """With at most 2^b distinct values the levels are those values (the rest repeat the last): every value
    decodes exactly and the report says 'exact'."""
    rng = np.random.default_rng(bits)
    distinct = rng.normal(0, 1, max(1, (1 << bits) - 1))
    values = rng.choice(distinct, 300)
    q, report = lloyd_max_quantizer(values, bits, return_report=True)
    assert report == {"exact": 0.0}
    assert np.array_equal(q.decode(q.encode(values)), values)


def test_lloyd_max_beats_uniform_on_peaked_values():
    """On Laplacian (peaked) values Lloyd-Max moves levels towards the peak and gains over the best uniform
    quantizer by more than LAPLACE_GAIN_DB at 4 bits: the iteration does something."""
    values = DISTRIBUTIONS["laplace"]
    best_uniform = min(mse(uniform_quantizer(values, 4, kind), values) for kind in KINDS)
    gain = 10 * math.log10(best_uniform / mse(lloyd_max_quantizer(values, 4), values))
    assert gain > LAPLACE_GAIN_DB


def _threshold_sets():
    """Named sorted threshold sets: Lloyd-Max midpoints of several distributions and widths, and edge cases."""
    sets = {}
    for name in ("uniform", "laplace", "bimodal", "offset_1e3", "near_constant_1e-12"):
        for bits in (1, 2, 4, 6, 8):
            levels = lloyd_max_quantizer(DISTRIBUTIONS[name], bits).levels
            sets[f"{name}-{bits}"] = 0.5 * (levels[1:] + levels[:-1])
    rng = np.random.default_rng(11)
    sets["clustered"] = np.sort(np.concatenate([rng.normal(0, 1e-4, 200), rng.normal(5, 1, 55)]))
    sets["repeated"] = np.array([0.1, 0.2, 0.2, 0.2, 0.7])
    sets["all_equal"] = np.full(7, 0.3)
    sets["one"] = np.array([0.25])
    return sets


THRESHOLD_SETS = _threshold_sets()


@pytest.mark.parametrize("name", sorted(THRESHOLD_SETS))
def test_threshold_buckets_equal_binary_search(name):
    """The bucketed count of thresholds <= x (the nearest-level encoder) equals np.searchsorted(..., 'right')
    exactly: for values spread over and beyond the thresholds, values exactly on each threshold and on its
    float neighbours, and +-inf; clustered or repeated thresholds take the binary search itself."""
    t = THRESHOLD_SETS[name]
    rng = np.random.default_rng(len(t))
    span = max(t[-1] - t[0], 1e-12)
    x = np.concatenate([rng.uniform(t[0] - 0.1 * span, t[-1] + 0.1 * span, 20000), t,
                        np.nextafter(t, -np.inf), np.nextafter(t, np.inf), [-np.inf, np.inf]])
    got = ThresholdBuckets(t).count_at_or_below(x)
    assert got.dtype == np.uint32
    assert np.array_equal(got, np.searchsorted(t, x, side="right"))


def test_threshold_buckets_use_the_grid_for_lloyd_max_levels():
    """Lloyd-Max levels of real-looking data (Laplacian, 4 and 8 bits) get the grid, not the fallback, and
    need few steps; thresholds clustered far below the grid's resolution fall back."""
    for bits in (4, 8):
        levels = lloyd_max_quantizer(DISTRIBUTIONS["laplace"], bits).levels
        buckets = ThresholdBuckets(0.5 * (levels[1:] + levels[:-1]))
        assert buckets.table is not None and buckets.table[3] <= ThresholdBuckets.MAX_STEPS
    assert ThresholdBuckets(THRESHOLD_SETS["clustered"]).table is None


# --------------------------------------------------------------------------- bit packing

def _random_layout(seed):
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 17, rng.integers(1, 13)).tolist()
    n = int(rng.integers(1, 40))
    codes = np.stack([rng.integers(0, 1 << b, n) for b in bits], axis=1)
    return codes, bits


@pytest.mark.parametrize("seed", range(40))
def test_pack_then_unpack_is_the_identity_and_matches_the_reference(seed):
    """For random layouts (1-12 fields of 0-16 bits, so fields cross 64-bit words) and random codes: the fast
    packer gives the same bytes as the bit-string reference, byte_count(bits) of them, and unpacking them
    gives the codes back."""
    codes, bits = _random_layout(seed)
    packed = pack_fields(codes, bits)
    assert packed.dtype == np.uint8 and packed.shape == (codes.shape[0], byte_count(bits))
    assert np.array_equal(packed, pack_fields_reference(codes, bits))
    assert np.array_equal(unpack_fields(packed, bits), codes)


def test_unpack_ignores_trailing_padding():
    """Unpacking from a stream padded with zero bytes to a whole number of 32-bit words (as the INT
    attributes store it) gives the same codes."""
    codes, bits = _random_layout(3)
    packed = pack_fields(codes, bits)
    padded = np.zeros((packed.shape[0], 4 * -(-packed.shape[1] // 4) + 4), dtype=np.uint8)
    padded[:, :packed.shape[1]] = packed
    assert np.array_equal(unpack_fields(padded, bits), codes)


def test_m2_layout_is_most_significant_bit_first():
    """Ko & Ko's M2 first word: p0 in bits 31..24, p1 in 23..18, then p2, p3, p4 (6 bits), then the four
    4-bit fields; unused bits 0. Codes 0xAB, 0b111111 and all others 0 give bytes AB FC 00 00 00 00, and
    the last field's code 0xF gives a last byte 0x0F."""
    bits = [8, 6, 6, 6, 6, 4, 4, 4, 4]
    codes = np.zeros((2, 9), dtype=np.int64)
    codes[0, :2] = [0xAB, 0b111111]
    codes[1, 8] = 0xF
    packed = pack_fields(codes, bits)
    assert packed[0].tolist() == [0xAB, 0xFC, 0, 0, 0, 0]
    assert packed[1].tolist() == [0, 0, 0, 0, 0, 0x0F]


def test_zero_width_fields_take_no_bits():
    """0-bit fields store nothing (and must hold code 0); a layout of only 0-bit fields packs to 0 bytes."""
    codes = np.array([[0, 5, 0, 1]])
    assert np.array_equal(pack_fields(codes, [0, 3, 0, 1]), [[0b10110000]])
    assert pack_fields(np.zeros((3, 2), dtype=int), [0, 0]).shape == (3, 0)
    assert np.array_equal(unpack_fields(np.zeros((3, 0), dtype=np.uint8), [0, 0]), np.zeros((3, 2)))


@pytest.mark.parametrize("codes, bits, message", [
    ([[16]], [4], "does not fit"),
    ([[1]], [0], "does not fit"),
    ([[-1, 0]], [4, 4], "negative"),
    ([[0, 0]], [4], r"codes must be \(n, 1\)"),
    ([[0]], [33], "0 to 32"),
])
def test_bad_codes_are_refused(codes, bits, message):
    """A code wider than its field, a negative code (which would wrap to 2^64 - 1 and spill into the other
    fields), a shape that does not match the layout and a field over 32 bits raise ValueError."""
    with pytest.raises(ValueError, match=message):
        pack_fields(np.array(codes), bits)

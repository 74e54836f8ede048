"""The counter-based random numbers: determinism, independent streams, the range [0, 1), uniformity.

The hash is splitmix64's finaliser (Steele et al. 2014) applied twice to index * golden ^ key(seed,
stream). A slow pure-Python version of that recipe checks the numpy one, pinned values catch a
change to the hash (every bake's rays would move), and the finaliser's inverse builds the
indices whose hash is all ones, the one place a careless float conversion would give 1.0.
"""

import math

import numpy as np
import pytest

from shprt_addon.core.sampling.hash_random import hash_uint32, uniform_floats

MASK64 = (1 << 64) - 1
GOLDEN, M1, M2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
SEED_KEY, STREAM_KEY = 0x632BE59BD9B4E019, 0xD1B54A32D192ED03
#: The largest value uniform_floats can return: 24 random bits, 1 - 2^-24.
LARGEST_FLOAT = 1.0 - 2.0 ** -24
#: Chi-square thresholds that a uniform source exceeds with probability 1e-6 (Wilson-Hilferty:
#: k (1 - 2/(9k) + 4.753 sqrt(2/(9k)))^3 with 4.753 the normal's 1e-6 upper quantile).
#: The seeds are fixed, so each test's outcome is too; a biased hash lands far beyond these.
CHI2_P1E6 = {63: 131.7, 255: 377.2}
#: Standard errors allowed for a mean or correlation of independent values (as above, 1e-6).
SIGMAS = 5.0


def mix64_reference(x):
    x ^= x >> 30
    x = (x * M1) & MASK64
    x ^= x >> 27
    x = (x * M2) & MASK64
    return x ^ (x >> 31)


def hash_reference(seed, index, stream=0):
    """One hash in plain Python integers (the slow, obvious form of :func:`hash_uint32`)."""
    x = (index * GOLDEN) & MASK64
    x ^= (seed * SEED_KEY + stream * STREAM_KEY) & MASK64
    return mix64_reference(mix64_reference(x)) >> 32


def _unxorshift(x, shift):
    """Inverse of x ^= x >> shift on 64 bits: repeat until every bit has been recovered."""
    y = x
    for _ in range(64 // shift + 1):
        y = x ^ (y >> shift)
    return y


def unmix64(x):
    x = _unxorshift(x, 31)
    x = (x * pow(M2, -1, 1 << 64)) & MASK64
    x = _unxorshift(x, 27)
    x = (x * pow(M1, -1, 1 << 64)) & MASK64
    return _unxorshift(x, 30)


def index_with_hash(seed, stream, hashed64):
    """The index whose 64-bit mix before the final shift is ``hashed64`` (the finaliser is a bijection)."""
    x = unmix64(unmix64(hashed64)) ^ ((seed * SEED_KEY + stream * STREAM_KEY) & MASK64)
    return (x * pow(GOLDEN, -1, 1 << 64)) & MASK64


def test_matches_the_plain_python_recipe():
    rng = np.random.default_rng(0)
    indices = rng.integers(0, 2 ** 62, 200, dtype=np.int64)
    for seed, stream in [(0, 0), (1, 0), (1, 5), (2 ** 40 + 3, 2), (123456789, 4)]:
        got = hash_uint32(seed, indices, stream)
        assert got.dtype == np.uint32 and got.shape == indices.shape
        assert got.tolist() == [hash_reference(seed, int(i), stream) for i in indices]


def test_known_answers():
    """Pinned values: a change here moves every ray of every bake (and every saved bake's noise).
    (0, 0, 0) hashes to 0 because the finaliser fixes 0; any other input is scrambled."""
    assert hash_uint32(0, np.arange(4)).tolist() == [0x00000000, 0x48218226, 0xCD73FE3D, 0x7B476C5A]
    assert hash_uint32(12345, [0, 1, 2 ** 40], 3).tolist() == [0xA7D8AC94, 0xCF3DD3D5, 0xFB9F2291]
    assert uniform_floats(1, [0, 1, 2], 2).tolist() == [0x425540 * 2.0 ** -24, 0x6F4F47 * 2.0 ** -24,
                                                       0x9928F7 * 2.0 ** -24]


def test_same_seed_and_index_give_the_same_value_in_any_batch():
    """Counter-based: the value of index i does not depend on the other indices in the call, so a bake
    cut into chunks draws the same numbers."""
    indices = np.arange(1000)
    whole = hash_uint32(7, indices, 1)
    np.testing.assert_array_equal(whole, hash_uint32(7, indices, 1))
    np.testing.assert_array_equal(whole, np.concatenate([hash_uint32(7, indices[:333], 1),
                                                         hash_uint32(7, indices[333:], 1)]))
    np.testing.assert_array_equal(whole[::-1], hash_uint32(7, indices[::-1], 1))
    assert hash_uint32(7, [999], 1)[0] == whole[999]


@pytest.mark.parametrize("other", [(1, 0), (0, 1), (2, 3), (2 ** 32, 0), (0, 2 ** 32)])
def test_different_seeds_and_streams_are_different_streams(other):
    """Two (seed, stream) keys agree on about n / 2^32 of n indices by chance, and are uncorrelated."""
    n = 100_000
    a = hash_uint32(0, np.arange(n), 0)
    b = hash_uint32(other[0], np.arange(n), other[1])
    assert np.count_nonzero(a == b) <= 3                   # expected 2.3e-5; 3 has probability ~1e-15
    assert abs(np.corrcoef(a.astype(np.float64), b.astype(np.float64))[0, 1]) < SIGMAS / math.sqrt(n)


def test_uniform_floats_lie_in_the_half_open_unit_interval():
    u = uniform_floats(3, np.arange(200_000), 0)
    assert u.dtype == np.float64
    assert u.min() >= 0.0 and u.max() < 1.0
    np.testing.assert_array_equal(u * 2.0 ** 24, np.floor(u * 2.0 ** 24))  # 24 bits: exact in float32 too
    np.testing.assert_array_equal(u.astype(np.float32).astype(np.float64), u)


@pytest.mark.parametrize("seed, stream", [(0, 0), (9, 2), (2 ** 50 + 1, 5)])
def test_the_largest_hash_gives_one_minus_an_ulp_never_one(seed, stream):
    """Built by inverting the finaliser: the index hashing to 0xFFFFFFFF gives 1 - 2^-24 (< 1.0, also as
    float32), the index hashing to 0 gives exactly 0.0."""
    top = index_with_hash(seed, stream, 0xFFFFFFFF_FFFFFFFF)
    bottom = index_with_hash(seed, stream, 0x00000000_12345678)
    assert hash_uint32(seed, np.array([top], dtype=np.uint64), stream)[0] == 0xFFFFFFFF
    values = uniform_floats(seed, np.array([top, bottom], dtype=np.uint64), stream)
    assert values.tolist() == [LARGEST_FLOAT, 0.0]
    assert np.float32(values[0]) < np.float32(1.0)


def test_bucket_counts_are_uniform():
    """64 buckets of 2^16 values: the chi-square statistic stays below its 1e-6 threshold, for each
    of a few seeds and streams (a hash that lost a bit or favoured a half would not)."""
    n, buckets = 2 ** 16, 64
    for seed, stream in [(0, 0), (1, 1), (42, 3), (2 ** 33, 5)]:
        counts = np.bincount((uniform_floats(seed, np.arange(n), stream) * buckets).astype(int), minlength=buckets)
        expected = n / buckets
        assert np.sum((counts - expected) ** 2 / expected) < CHI2_P1E6[buckets - 1], (seed, stream)


def test_pairs_are_uniform_in_the_square():
    """Successive indices and two streams of one index, in 16 x 16 buckets: no structure between them
    (the stratified sampler's two jitters and the azimuth come from one index, different streams)."""
    n, side = 2 ** 16, 16
    expected = n / side ** 2
    u = uniform_floats(5, np.arange(n + 1), 1)
    pairs = [(u[:-1], u[1:]), (u[:-1], uniform_floats(5, np.arange(n), 2))]
    for first, second in pairs:
        cell = (first * side).astype(int) * side + (second * side).astype(int)
        counts = np.bincount(cell, minlength=side ** 2)
        assert np.sum((counts - expected) ** 2 / expected) < CHI2_P1E6[side ** 2 - 1]


def test_indices_beyond_32_bits_are_distinct():
    """Indices are 64-bit: i and i + 2^32 (a big scene's points times rays) hash differently."""
    i = np.arange(1000, dtype=np.uint64)
    assert np.count_nonzero(hash_uint32(1, i) == hash_uint32(1, i + np.uint64(2 ** 32))) <= 1

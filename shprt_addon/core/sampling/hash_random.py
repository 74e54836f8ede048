"""Counter-based random numbers: the same (seed, index) always gives the same value. No bpy use.

A bake must be deterministic for a given seed and must give bit-identical results
whether its vertices go through in one piece or in chunks (a render farm splits a
big scene). So nothing here has state: every random number is a hash of the seed,
the sample point's global index and a stream number (splitmix64's finaliser,
Steele et al. 2014).
"""

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix64(x):
    x = x.copy()
    x ^= x >> np.uint64(30)
    x *= _M1
    x ^= x >> np.uint64(27)
    x *= _M2
    x ^= x >> np.uint64(31)
    return x


def hash_uint32(seed, indices, stream=0):
    """(n,) uint32 hashes of (seed, index, stream) for an (n,) integer array of indices."""
    with np.errstate(over="ignore"):
        x = np.asarray(indices, dtype=np.uint64) * _GOLDEN
        x ^= np.uint64((int(seed) * 0x632BE59BD9B4E019 + int(stream) * 0xD1B54A32D192ED03) & 0xFFFFFFFFFFFFFFFF)
        return (_mix64(_mix64(x)) >> np.uint64(32)).astype(np.uint32)


def uniform_floats(seed, indices, stream=0):
    """(n,) float64 in [0, 1) from :func:`hash_uint32` (24 random bits, exact in float32 too)."""
    return (hash_uint32(seed, indices, stream) >> np.uint32(8)).astype(np.float64) * 2.0 ** -24

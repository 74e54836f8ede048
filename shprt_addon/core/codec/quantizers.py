"""Scalar quantizers as Ko & Ko use the words, each a table of reconstruction levels. No bpy use.

Ko and Ko 2008, "Scalar Quantizer and Scale-Bias": a coefficient's range over the
mesh, [low, high], is scanned first ("Scan each sets of coefficients to get
range"); then, with b bits,

- **mid-rise** (Ko & Ko's M1): 2^b - 1 equal steps, levels low + i (high - low) /
  (2^b - 1) for i = 0 .. 2^b - 1. The ends of the range, and so the DC level, are
  reconstructed exactly ("can construct the DC-level exactly"). Encoding rounds:
  ``floor((x - low) * scale + 0.5)`` (Ko & Ko's ``half = 0.5``).
- **mid-tread** (Ko & Ko's "mid-thread"): 2^b equal bins, reconstructed at their
  centres low + (i + 1/2)(high - low) / 2^b. "More accurate overall but cannot
  reconstruct the DC-level". Encoding truncates: ``floor((x - low) * scale)``
  (Ko & Ko's ``half = 0``), clamped to the last bin.

Every quantizer is returned as a sorted table of levels; the decoded value of code
p is ``levels[p]`` for every method (docs/INTERFACE.md), and uniform tables also carry
their scale and bias for shaders that decode arithmetically.
"""

import numpy as np

#: The uniform quantizer kinds, whose levels are bias + step * i (a shader may decode
#: them arithmetically); the other kind is "lloyd-max" (a table).
QUANTIZER_KINDS = ("midrise", "midtread")

#: Largest field width any method uses (the automatic allocation's cap).
MAX_FIELD_BITS = 16


class Quantizer:
    """A quantizer of one coefficient: its levels and how to find a value's code.

    Attributes
    ----------
    bits : int, 0 .. MAX_FIELD_BITS (0: one level, nothing stored).
    levels : (2**bits,) float64, non-decreasing reconstruction levels.
    kind : 'midrise', 'midtread' or 'lloyd-max'.
    bias, step : floats for uniform kinds: level i = bias + step * i.
    """

    def __init__(self, bits, levels, kind, bias=None, step=None):
        self.bits, self.levels, self.kind = bits, np.asarray(levels, dtype=np.float64), kind
        self.bias, self.step = bias, step
        self._buckets = None                                 # built on the first nearest-level encode

    def encode(self, values):
        """(n,) uint32 codes of (n,) values: the nearest level (uniform kinds as Ko & Ko round)."""
        x = np.asarray(values, dtype=np.float64)
        top = len(self.levels) - 1
        if top == 0 or (self.kind in QUANTIZER_KINDS and not self.step):
            return np.zeros(x.shape, dtype=np.uint32)      # one level, or a constant coefficient
        if self.kind in QUANTIZER_KINDS:
            # mid-rise floor((x - low) / step + 0.5); mid-tread floor((x - bias) / step + 0.5), in place
            scaled = np.subtract(x, self.levels[0] if self.kind == "midrise" else self.bias)
            scaled /= self.step
            scaled += 0.5
            np.floor(scaled, out=scaled)
            np.clip(scaled, 0, top, out=scaled)
            return scaled.astype(np.uint32)
        # Nearest level: decision thresholds at the midpoints (Lloyd-Max's rule too); the
        # code is the number of thresholds <= x.
        if self._buckets is None:
            self._buckets = ThresholdBuckets(0.5 * (self.levels[1:] + self.levels[:-1]))
        return self._buckets.count_at_or_below(x)

    def decode(self, codes):
        return self.levels[np.asarray(codes, dtype=np.int64)]


class ThresholdBuckets:
    """Counts of sorted thresholds <= x, for many x: a binary search (np.searchsorted) made cheaper.

    A uniform grid of cells (width w) spans the thresholds. For x in cell c, exactly
    the thresholds below the edge of cell c - 1 are surely <= x, and none above the
    edge of cell c + 2 can be: the count starts at the first number and then steps
    up one threshold at a time, ``steps`` times (the most thresholds any three
    adjacent cells hold). A step past the true count changes nothing (the next
    threshold is > x), so the result equals searchsorted(thresholds, x, 'right')
    exactly, whatever the rounding of the cell index, which is far below a cell.
    A pass over 1M values costs a gather and a compare; 255 thresholds take about
    half the binary search's time. Thresholds too clustered for the grid (more
    than MAX_STEPS in three cells), or a grid too fine for float64 near the values,
    fall back to the binary search.
    """

    #: Cells per threshold: more cells, fewer steps, a larger table (16 x 255 = 4080 cells at 8 bits).
    CELLS_PER_THRESHOLD = 16
    MAX_STEPS = 8
    #: A cell must be this many ulps of the values wide, so that rounding moves an index by << 1 cell.
    MIN_CELL_ULPS = 1 << 20

    def __init__(self, thresholds):
        self.thresholds = np.asarray(thresholds, dtype=np.float64)
        self.table = None
        t = self.thresholds
        if t.size < 2 or not t[-1] > t[0]:
            return
        cells = self.CELLS_PER_THRESHOLD * t.size
        width = (t[-1] - t[0]) / cells
        if width < self.MIN_CELL_ULPS * np.spacing(max(abs(t[0]), abs(t[-1]))):
            return
        c = np.arange(cells)
        # Surely <= x in cell c: thresholds below edge c - 1; possibly: up to edge c + 2.
        low = np.searchsorted(t, t[0] + (c - 1) * width, side="left")
        high = np.searchsorted(t, t[0] + (c + 2) * width, side="right")
        low[0], high[-1] = 0, t.size                   # below and above the grid
        steps = int((high - low).max())
        if steps > self.MAX_STEPS:
            return
        # The sentinel after the last threshold is NaN, which no x (not even +inf) is >= to.
        self.table = (t[0], 1.0 / width, low.astype(np.intp), steps, np.append(t, np.nan))

    def count_at_or_below(self, values):
        """(n,) uint32: for each value, how many thresholds are <= it (searchsorted 'right')."""
        x = np.asarray(values, dtype=np.float64)
        if self.table is None:
            return np.searchsorted(self.thresholds, x, side="right").astype(np.uint32)
        origin, scale, low, steps, padded = self.table
        cells = np.subtract(x, origin)
        cells *= scale
        # Clamp before the cast (no overflow; truncation is then floor); fmax/fmin also send a NaN
        # to cell 0 rather than to an invalid index (callers refuse NaN before: check_transfer).
        np.fmax(cells, 0, out=cells)
        np.fmin(cells, len(low) - 1, out=cells)
        counts = low[cells.astype(np.intp)]
        for _ in range(steps):
            counts += x >= padded[counts]
        return counts.astype(np.uint32)


def value_range(values):
    """(low, high) of finite values; ValueError on NaN or Inf (nothing is quantized silently)."""
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("cannot quantize an empty set of values")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{int(np.count_nonzero(~np.isfinite(x)))} values are NaN or Inf")
    return float(x.min()), float(x.max())


def check_field_bits(bits):
    """ValueError unless a field of ``bits`` bits is one a quantizer can have: 0 to MAX_FIELD_BITS."""
    if not 0 <= bits <= MAX_FIELD_BITS:
        raise ValueError(f"a field has 0 to {MAX_FIELD_BITS} bits, got {bits}")


def uniform_quantizer(values, bits, kind="midrise"):
    """Ko & Ko's scale-bias quantizer of ``values`` with ``bits`` bits, as a level table."""
    if kind not in QUANTIZER_KINDS:
        raise ValueError(f"quantizer kind must be one of {', '.join(QUANTIZER_KINDS)}, got {kind!r}")
    check_field_bits(bits)
    low, high = value_range(values)
    count = 1 << bits
    if bits == 0 or high == low:
        # One level (or a constant coefficient): the range's middle, exact for a constant.
        middle = 0.5 * (low + high) if bits == 0 else low
        levels = np.full(count, middle)
        return Quantizer(bits, levels, kind, bias=middle, step=0.0)
    if kind == "midrise":
        step = (high - low) / (count - 1)
        levels = low + step * np.arange(count)
        levels[-1] = high                               # exact ends
        return Quantizer(bits, levels, kind, bias=low, step=step)
    step = (high - low) / count
    levels = low + step * (np.arange(count) + 0.5)
    return Quantizer(bits, levels, kind, bias=low + 0.5 * step, step=step)

"""Lloyd-Max quantizers: 1-D k-means over one coefficient's values. No bpy use.

Ko & Ko (2008, "Lloyd-Max Iteration"): given bins t_k .. t_k+1, each
level q_k becomes the centroid of its bin, each threshold t_k the midpoint of
q_k-1 and q_k; repeat until nothing moves. The values are sorted once and their
prefix sums kept, so an iteration costs O(levels log n) whatever the mesh size.

"Sensitive to initial condition": :func:`lloyd_max_quantizer` starts from several
initial conditions (uniform mid-tread levels, equal-count quantiles, and
mid-rise levels) and keeps the one with the lowest mean squared error. With fewer
distinct values than levels, the levels are the distinct values themselves
(exact), padded by repeating the last.
"""

import numpy as np

from .quantizers import Quantizer, check_field_bits, value_range

#: Iterations stop when the MSE improves by less than this fraction (or after MAX_ITERATIONS).
RELATIVE_TOLERANCE = 1e-10
MAX_ITERATIONS = 500


class _SortedValues:
    """Sorted values and prefix sums of (x - centre) and its square, centre the middle of the range.

    Centring matters: a bin's squared error S2 - 2 q S1 + n q^2 is a difference of
    prefix sums of size n x^2, so for values far from 0 compared with their spread
    (0.5 + 1e-12 u, or 1e3 + 1e-3 u) the raw sums cancel to noise and the MSE that
    picks the winning start and stops the iteration is garbage. About the centre
    the sums are of size n (range / 2)^2, and the error is relative to the range.
    """

    def __init__(self, values):
        self.x = np.sort(np.asarray(values, dtype=np.float64).ravel())
        self.centre = 0.5 * (self.x[0] + self.x[-1])
        y = self.x - self.centre
        self.sums = np.concatenate([[0.0], np.cumsum(y)])
        self.squares = np.concatenate([[0.0], np.cumsum(y * y)])

    def mse_and_centroids(self, levels):
        """MSE of nearest-level quantization with ``levels`` (sorted), and each bin's centroid."""
        thresholds = 0.5 * (levels[1:] + levels[:-1])
        # A value on a threshold goes to the upper bin, as Quantizer.encode sends it (a rounded
        # threshold is not exactly halfway, so the side changes the error of such a value).
        edges = np.concatenate([[0], np.searchsorted(self.x, thresholds, side="left"), [self.x.size]])
        counts = np.diff(edges)
        sums = np.diff(self.sums[edges])
        squares = np.diff(self.squares[edges])
        # sum over a bin of (y - p)^2 = S2 - 2 p S1 + n p^2, with y = x - centre and p = q - centre
        shifted = levels - self.centre
        sse = np.sum(squares - 2.0 * shifted * sums + counts * shifted * shifted)
        centroids = np.where(counts > 0, self.centre + sums / np.maximum(counts, 1), levels)
        return max(float(sse), 0.0) / self.x.size, centroids


def _iterate(data, levels):
    mse, centroids = data.mse_and_centroids(levels)
    for _ in range(MAX_ITERATIONS):
        new_levels = np.sort(centroids)
        new_mse, new_centroids = data.mse_and_centroids(new_levels)
        if new_mse > mse * (1.0 - RELATIVE_TOLERANCE) or new_mse == 0.0:
            if new_mse < mse:
                levels, mse = new_levels, new_mse
            break
        levels, mse, centroids = new_levels, new_mse, new_centroids
    return levels, mse


def initial_conditions(data, count):
    """The starts tried: mid-tread levels, equal-count quantiles, mid-rise levels."""
    low, high = data.x[0], data.x[-1]
    uniform = low + (high - low) * (np.arange(count) + 0.5) / count
    quantiles = np.quantile(data.x, (np.arange(count) + 0.5) / count)
    ends = np.linspace(low, high, count)
    return {"mid-tread": uniform, "quantiles": quantiles, "mid-rise": ends}


def lloyd_max_quantizer(values, bits, return_report=False):
    """The best Lloyd-Max quantizer of ``values`` over several starts.

    Returns a Quantizer (kind 'lloyd-max'); with ``return_report``, also a dict of
    each start's final MSE and the winner.
    """
    check_field_bits(bits)
    low, high = value_range(values)
    count = 1 << bits
    data = _SortedValues(values)
    distinct = np.unique(data.x)
    report = {}
    if distinct.size <= count:
        levels = np.concatenate([distinct, np.full(count - distinct.size, distinct[-1])])
        best, report["exact"] = levels, 0.0
    else:
        best, best_mse = None, np.inf
        for name, start in initial_conditions(data, count).items():
            levels, mse = _iterate(data, np.sort(start))
            report[name] = mse
            if mse < best_mse:
                best, best_mse, report["winner"] = levels, mse, name
    quantizer = Quantizer(bits, best, "lloyd-max")
    return (quantizer, report) if return_report else quantizer

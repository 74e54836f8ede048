"""Compressing transfer vectors to a few bytes per vertex: Ko & Ko's M1-M4 and an automatic one. No bpy use.

Ko and Ko 2008, "Our PRT Compression": per mesh, per coefficient, a scalar
quantizer over the coefficient's range, and the codes packed into bit fields.

=========  =====  ======================================  ==============================
method     bytes  bits per coefficient 0; 1-3; 4-8          quantizers
=========  =====  ======================================  ==============================
M1         9      8; 8, 8, 8; 8, 8, 8, 8, 8                uniform (kind: mid-rise default)
M2         6      8; 6, 6, 6; 6, 4, 4, 4, 4                uniform
M3         6      as M2                                    uniform, Lloyd-Max on 5-8 (the
                                                           four 4-bit terms)
M4         4      5; 4, 4, 4; 3, 3, 3, 3, 3                uniform
auto       4/6/8  chosen per mesh for a 32/48/64-bit        the best of mid-rise, mid-tread
                  budget (:func:`allocate_bits`)           and Lloyd-Max per coefficient
=========  =====  ======================================  ==============================

"Remove 4PI factor from coefficients" (Ko & Ko's M1): their Monte Carlo sums
carried the constant 4 pi of uniform sphere sampling, and they divided it out so
that the coefficients fit a fixed fixed-point range. shprt's transfer has no such
factor (cosine-weighted rays, weight pi / rays, already applied), and its
scale-bias is per coefficient and per mesh, so any constant factor cancels: the
step is a no-op here.

For fewer than 3 bands a method keeps its first bands**2 fields; above 3 bands only
the float path exists.
"""

from dataclasses import dataclass

import numpy as np

from ..bands import sh_band_of
from .bit_packing import byte_count, pack_columns, unpack_columns
from .lloyd_max import lloyd_max_quantizer
from ..colour import luminance
from .quantizers import QUANTIZER_KINDS, Quantizer, uniform_quantizer, value_range

METHOD_BITS = {
    "M1": [8, 8, 8, 8, 8, 8, 8, 8, 8],
    "M2": [8, 6, 6, 6, 6, 4, 4, 4, 4],
    "M3": [8, 6, 6, 6, 6, 4, 4, 4, 4],
    "M4": [5, 4, 4, 4, 3, 3, 3, 3, 3],
}
#: M3's Lloyd-Max coefficients: "only used for 4 of the 2nd order terms".
M3_LLOYD_MAX = (5, 6, 7, 8)
QUANTIZED_METHODS = ("M1", "M2", "M3", "M4", "auto")
METHODS = ("float",) + QUANTIZED_METHODS
AUTO_BUDGETS = (32, 48, 64)
#: How RGB transfer (--bounces) is packed beside the direct codes (core/codec/rgb_codecs.py).
RGB_CODECS = ("3x48", "3x32", "48+565")
#: docs/NOTES-bounces.md: under 1% shaded error on every object measured.
DEFAULT_RGB_CODEC = "3x48"
#: What the automatic allocation minimises (CompressionSettings.objective).
OBJECTIVES = ("coefficients", "shading")
#: The automatic allocation gives a coefficient at most this many bits.
AUTO_MAX_FIELD_BITS = 12
#: Lloyd-Max is designed on at most this many values per coefficient (a random
#: subset, fixed seed): beyond it the levels hardly move, and design stays fast.
DESIGN_SAMPLE = 1 << 16
#: Above this width a Lloyd-Max design is not tried (uniform is within a few
#: hundredths of a dB there, and 2^12 levels would be a large table).
LLOYD_MAX_MAX_BITS = 8


@dataclass(frozen=True)
class CompressionSettings:
    """How a bake stores its transfer: 'float', or a quantized method with its options."""

    method: str = "float"
    quantizer: str = "midrise"
    budget: int = 48
    #: What the automatic allocation minimises: 'coefficients' (the coefficient
    #: PSNR) or 'shading' (the shaded error under the bake's light, rotation-proof).
    objective: str = "coefficients"
    #: With RGB transfer (bounces): how it is packed (RGB_CODECS; rgb_codecs.channel_settings says
    #: which method each channel gets from ``method``).
    rgb_codec: str = DEFAULT_RGB_CODEC

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.quantizer not in QUANTIZER_KINDS:
            raise ValueError(f"quantizer must be one of {', '.join(QUANTIZER_KINDS)}, got {self.quantizer!r}")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if self.rgb_codec not in RGB_CODECS:
            raise ValueError(f"the RGB codec must be one of {', '.join(RGB_CODECS)}, got {self.rgb_codec!r}")
        if self.method == "auto" and self.budget not in AUTO_BUDGETS:
            raise ValueError(f"the automatic allocation's budget is one of {AUTO_BUDGETS} bits, got {self.budget}")

    @property
    def quantized(self):
        return self.method != "float"

    def check_bands(self, bands):
        if self.quantized and bands > 3:
            raise ValueError(f"method {self.method} stores at most 3 bands; {bands} bands need --method float")

    def design(self, transfer, light=None):
        weights = None
        if self.method == "auto" and self.objective == "shading" and light is not None:
            weights = shading_weights(transfer, light)
        return design_codec(transfer, self.method, self.quantizer, self.budget, weights)


class Codec:
    """A mesh's compression: fields, quantizers, and how to pack and unpack.

    Attributes
    ----------
    method : str; bits : list of int (one per coefficient); quantizers : list of Quantizer.
    """

    def __init__(self, method, bits, quantizers):
        self.method, self.bits, self.quantizers = method, [int(b) for b in bits], quantizers

    @property
    def bytes_per_vertex(self):
        return byte_count(self.bits)

    @property
    def levels(self):
        """list of (2**bits[k],) float64 level tables."""
        return [q.levels for q in self.quantizers]

    def encode(self, transfer):
        """(n, byte_count) uint8 packed codes of (n, k) transfer."""
        t = check_transfer(transfer, len(self.bits))
        # One coefficient per contiguous row: quantizing and packing a strided column costs twice as much.
        columns = np.ascontiguousarray(t.T)
        codes = np.empty(columns.shape, dtype=np.uint32)
        for k, q in enumerate(self.quantizers):
            codes[k] = q.encode(columns[k])
        return pack_columns(codes, self.bits)

    def decode(self, packed):
        """(n, k) float64 transfer from packed codes: levels[k][p_k] (docs/INTERFACE.md)."""
        codes = unpack_columns(packed, self.bits)
        columns = np.empty(codes.shape, dtype=np.float64)
        for k, q in enumerate(self.quantizers):
            np.take(q.levels, codes[k], out=columns[k])
        return np.ascontiguousarray(columns.T)

    def as_metadata(self):
        """JSON-ready description: enough for any decoder (levels) or an arithmetic one (scale, bias)."""
        return {
            "method": self.method,
            "bits": self.bits,
            "quantizers": [q.kind for q in self.quantizers],
            "levels": [q.levels.tolist() for q in self.quantizers],
            # Arithmetic decoders: value = bias + step * code (uniform kinds; 0 for Lloyd-Max).
            "bias": [float(q.bias) if q.bias is not None else 0.0 for q in self.quantizers],
            "step": [float(q.step) if q.step is not None else 0.0 for q in self.quantizers],
        }


def codec_from_metadata(data):
    """Rebuild a Codec from :meth:`Codec.as_metadata` (the mesh's stored description)."""
    quantizers = [Quantizer(b, levels, kind, bias if kind != "lloyd-max" else None,
                            step if kind != "lloyd-max" else None) for b, levels, kind, bias, step in
                  zip(data["bits"], data["levels"], data["quantizers"], data["bias"], data["step"])]
    return Codec(data["method"], data["bits"], quantizers)


def check_transfer(transfer, coefficients=None):
    t = np.asarray(transfer, dtype=np.float64)
    if t.ndim != 2 or t.shape[0] == 0 or (coefficients is not None and t.shape[1] != coefficients):
        raise ValueError(f"transfer must be (n >= 1, {coefficients or 'k'}), got {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"transfer has {int(np.count_nonzero(~np.isfinite(t)))} NaN or Inf values; nothing quantized")
    return t


def _design_sample(values):
    if values.size <= DESIGN_SAMPLE:
        return values
    picks = np.random.default_rng(0).choice(values.size, DESIGN_SAMPLE, replace=False)
    # Keep the extremes, so the levels span the whole range.
    return np.concatenate([values[picks], [values.min(), values.max()]])


def _lloyd_max(values, bits):
    return lloyd_max_quantizer(_design_sample(values), bits)


def normalised_mse(values, quantizer):
    """MSE of quantizing ``values`` divided by their range squared (0 for a constant)."""
    low, high = value_range(values)
    if high == low:
        return 0.0
    error = quantizer.decode(quantizer.encode(values)) - values
    return float(np.mean(error * error)) / (high - low) ** 2


def best_quantizer(values, bits, sample=None):
    """The lowest-MSE of mid-rise, mid-tread and (up to LLOYD_MAX_MAX_BITS) Lloyd-Max,
    compared on the design sample (the full range is kept in it). ``sample``: the
    values' design sample when the caller already drew it (allocate_bits draws it
    once per coefficient rather than once per width)."""
    sample = _design_sample(values) if sample is None else sample
    # The sample holds the values' minimum and maximum, so its uniform quantizers are the values'.
    candidates = [uniform_quantizer(sample, bits, kind) for kind in QUANTIZER_KINDS]
    if 0 < bits <= LLOYD_MAX_MAX_BITS:
        candidates.append(lloyd_max_quantizer(sample, bits))
    errors = [normalised_mse(sample, q) for q in candidates]
    return candidates[int(np.argmin(errors))], min(errors)


def shading_weights(transfer, light):
    """(k,) weights that turn MSE / range^2 into the expected shaded squared error.

    The irradiance error is sum_k L_k delta_k; with independent errors its variance
    is sum_k L_k^2 MSE_k. The light may rotate after the bake, which mixes L within
    a band, so each coefficient takes its band's mean of (luminance L_lm)^2, which
    a rotation keeps.
    """
    t = check_transfer(transfer)
    k = t.shape[1]
    lum = luminance(np.asarray(light, dtype=np.float64)[:k])
    band_of = [sh_band_of(j)[0] for j in range(k)]
    power = {l: float(np.mean([lum[j] ** 2 for j in range(k) if band_of[j] == l])) for l in set(band_of)}
    ranges = t.max(axis=0) - t.min(axis=0)
    return np.array([ranges[j] ** 2 * power[band_of[j]] for j in range(k)])


def allocate_bits(transfer, budget, max_field_bits=AUTO_MAX_FIELD_BITS, weights=None):
    """Optimal bits per coefficient for a budget: exact dynamic programming over
    the measured distortion of each coefficient's best quantizer at each width.

    The objective is the sum over coefficients of MSE / range^2, the quantity whose
    mean sets the coefficient PSNR (compression_metrics.py), each term times
    ``weights[k]`` when given (:func:`shading_weights`: the shaded error). A greedy allocation
    is optimal only when every coefficient's distortion is convex in its bits; the
    DP is optimal regardless, and it may leave a coefficient at 0 bits (its level is
    the range's middle). Returns (bits, quantizers).
    """
    t = check_transfer(transfer)
    k = t.shape[1]
    widths = range(0, max_field_bits + 1)
    samples = [_design_sample(t[:, j]) for j in range(k)]
    table = [[best_quantizer(t[:, j], b, samples[j]) for b in widths] for j in range(k)]
    # cost[j][b] and DP over the budget.
    infinity = float("inf")
    best = [0.0] + [infinity] * budget           # best[used] after the coefficients so far
    choices = []
    for j in range(k):
        new = [infinity] * (budget + 1)
        pick = [0] * (budget + 1)
        for used in range(budget + 1):
            if best[used] == infinity:
                continue
            for b in widths:
                total = used + b
                if total > budget:
                    break
                value = best[used] + table[j][b][1] * (1.0 if weights is None else weights[j])
                if value < new[total]:
                    new[total], pick[total] = value, b
        choices.append(pick)
        best = new
    used = int(np.argmin(best))
    bits = [0] * k
    for j in reversed(range(k)):
        bits[j] = choices[j][used]
        used -= bits[j]
    return bits, [table[j][bits[j]][0] for j in range(k)]


def design_codec(transfer, method, quantizer_kind="midrise", budget=48, weights=None):
    """The codec of ``method`` for one mesh's (n, bands**2) transfer (bands <= 3).

    weights : optional (k,) per-coefficient weights for the automatic allocation."""
    t = check_transfer(transfer)
    k = t.shape[1]
    if k > 9:
        raise ValueError(f"method {method} stores at most 3 bands (9 coefficients); got {k} coefficients")
    if method == "auto":
        if budget not in AUTO_BUDGETS:
            raise ValueError(f"the automatic allocation's budget is one of {AUTO_BUDGETS} bits, got {budget}")
        bits, quantizers = allocate_bits(t, budget, weights=weights)
        return Codec(f"auto{budget}", bits, quantizers)
    if method not in METHOD_BITS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if quantizer_kind not in QUANTIZER_KINDS:
        raise ValueError(f"quantizer must be one of {', '.join(QUANTIZER_KINDS)}, got {quantizer_kind!r}")
    bits = METHOD_BITS[method][:k]
    quantizers = []
    for j in range(k):
        if method == "M3" and j in M3_LLOYD_MAX:
            quantizers.append(_lloyd_max(t[:, j], bits[j]))
        else:
            quantizers.append(uniform_quantizer(t[:, j], bits[j], quantizer_kind))
    return Codec(method, bits, quantizers)

"""Ko & Ko's M1-M4 and the automatic allocation: bounds, layouts, degenerate meshes, DP optimality, metrics.

Ko and Ko 2008, "Our PRT Compression". Real transfer comes from a small scene baked
here with the core (a ball resting on a ground grid, Embree, 64 rays): no bpy.
"""

import itertools
import json
import math

import numpy as np
import pytest

from quantizer_checks import quantizer_bound, rounding_slack
from shprt_addon.core.codec import compression
from shprt_addon.core.codec.compression import (AUTO_BUDGETS, CompressionSettings, allocate_bits,
                                          best_quantizer, codec_from_metadata, design_codec)
from shprt_addon.core.codec.metrics import coefficient_errors, energy_by_coefficient, shaded_errors
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene, merge_triangle_sets

#: Every way a codec can be asked for: (method, quantizer kind, budget).
CODECS = ([(m, k, 48) for m in ("M1", "M2", "M3", "M4") for k in ("midrise", "midtread")]
          + [("auto", "midrise", b) for b in AUTO_BUDGETS])
CODEC_IDS = [f"{m}-{k}" if m != "auto" else f"auto{b}" for m, k, b in CODECS]

#: bytes_per_vertex of each method: 72, 48, 48 and 32 bits; auto its budget.
EXPECTED_BYTES = {"M1": 9, "M2": 6, "M3": 6, "M4": 4}
#: Ko and Ko 2008's field widths per coefficient (DC; band 1; band 2), as the paper gives them:
#: M1 8 bits each; M2 and M3 8; 6, 6, 6; 6, 4, 4, 4, 4; M4 5; 4, 4, 4; 3, 3, 3, 3, 3.
PAPER_LAYOUTS = {"M1": [8] * 9, "M2": [8, 6, 6, 6, 6, 4, 4, 4, 4], "M3": [8, 6, 6, 6, 6, 4, 4, 4, 4],
                 "M4": [5, 4, 4, 4, 3, 3, 3, 3, 3]}

#: PSNR comparisons between codecs: the pooled PSNR is 10 log10 of a mean of MSEs;
#: the same MSEs summed in another order differ in the last bits (1e-12 dB).
PSNR_SLACK_DB = 1e-9


# --------------------------------------------------------------------------- data

def _grid(size, n):
    xs = np.linspace(-size, size, n + 1)
    x, y = np.meshgrid(xs, xs)
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    return v, np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])


def _uv_sphere(radius, centre, segments=24, rings=12):
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    unit = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    unit = np.concatenate([[[0, 0, 1]], unit, [[0, 0, -1]]])
    ring = lambda r: 1 + r * segments                       # noqa: E731  first vertex of ring r
    tris = [(0, ring(0) + s, ring(0) + (s + 1) % segments) for s in range(segments)]
    for r in range(rings - 2):
        for s in range(segments):
            a, b = ring(r) + s, ring(r) + (s + 1) % segments
            c, d = ring(r + 1) + s, ring(r + 1) + (s + 1) % segments
            tris += [(a, c, d), (a, d, b)]
    last = len(unit) - 1
    tris += [(ring(rings - 2) + s, last, ring(rings - 2) + (s + 1) % segments) for s in range(segments)]
    return centre + radius * unit, np.array(tris), unit


@pytest.fixture(scope="module")
def real_transfer():
    """(n, 9) transfer of a ball resting on a ground grid and of the grid, baked with Embree at 64 rays:
    contact shadows, open ground (many equal vertices at the range ends) and a sphere's spread of normals."""
    ground_v, ground_t = _grid(2.0, 16)
    ball_v, ball_t, ball_n = _uv_sphere(0.6, np.array([0.3, -0.2, 0.6]))
    v, t = merge_triangle_sets([(ground_v, ground_t), (ball_v, ball_t)])
    points = np.concatenate([ground_v, ball_v])
    normals = np.concatenate([np.tile([0.0, 0.0, 1.0], (len(ground_v), 1)), ball_n])
    return bake_transfer(points, normals, EmbreeOccluder(TriangleScene(v, t)), TransferSettings(rays=64))


def _random_transfer(n=1500, seed=0):
    """(n, 9) columns of different shapes: spread, peaked, skewed, bimodal, offset, signed."""
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(0, 0.886, n), rng.normal(0, 0.2, n), rng.laplace(0.1, 0.02, n),
                     rng.exponential(0.1, n), np.where(rng.random(n) < 0.5, -0.3, 0.4) + rng.normal(0, 0.01, n),
                     rng.normal(5.0, 1e-3, n), rng.uniform(-1, 1, n) ** 3, rng.beta(0.5, 0.5, n),
                     rng.normal(0, 1e-3, n)], axis=1)


def _round_trip(transfer, method, kind, budget):
    codec = design_codec(transfer, method, kind, budget)
    return codec, codec.decode(codec.encode(transfer))


def _check_bounds(transfer, codec, decoded):
    for k, q in enumerate(codec.quantizers):
        low, high = transfer[:, k].min(), transfer[:, k].max()
        error = np.abs(decoded[:, k] - transfer[:, k]).max()
        assert error <= quantizer_bound(q, low, high) + rounding_slack(low, high), (k, q.kind, q.bits)


# --------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("method, kind, budget", CODECS, ids=CODEC_IDS)
def test_every_method_is_within_its_bound_on_random_columns(method, kind, budget):
    """Each coefficient decodes within its quantizer's bound (uniform: step / 2 from the range; Lloyd-Max:
    half the widest level gap or the end levels' distance to the range ends) on columns of many shapes."""
    transfer = _random_transfer()
    codec, decoded = _round_trip(transfer, method, kind, budget)
    _check_bounds(transfer, codec, decoded)


@pytest.mark.parametrize("method, kind, budget", CODECS, ids=CODEC_IDS)
def test_every_method_is_within_its_bound_on_real_transfer(real_transfer, method, kind, budget):
    """The same bounds on baked transfer; and the packed stream is bytes_per_vertex bytes wide: 9 / 6 / 6 / 4,
    auto its budget / 8."""
    codec, decoded = _round_trip(real_transfer, method, kind, budget)
    _check_bounds(real_transfer, codec, decoded)
    expected = EXPECTED_BYTES.get(method, budget // 8)
    assert codec.bytes_per_vertex == expected
    assert codec.encode(real_transfer).shape == (len(real_transfer), expected)


def test_lloyd_max_designed_on_a_sample_still_spans_the_range(monkeypatch):
    """Above DESIGN_SAMPLE values M3's Lloyd-Max is designed on a random subset plus the extremes; the bound
    (which needs levels spanning the whole range) still holds on every value."""
    monkeypatch.setattr(compression, "DESIGN_SAMPLE", 256)
    transfer = _random_transfer(n=3000, seed=4)
    codec, decoded = _round_trip(transfer, "M3", "midrise", 48)
    assert [q.kind for q in codec.quantizers][5:] == ["lloyd-max"] * 4
    _check_bounds(transfer, codec, decoded)


@pytest.mark.parametrize("method", sorted(PAPER_LAYOUTS))
def test_layouts_and_quantizers_follow_the_paper(method):
    """The codec a method designs has the paper's field widths, which fill its bytes: 72, 48, 48 and 32 bits
    in 9, 6, 6 and 4 bytes, so the packed codes are exactly that wide. M3 uses Lloyd-Max on the four 4-bit
    coefficients 5-8 only, the others the chosen uniform kind."""
    transfer = _random_transfer(300)
    codec = design_codec(transfer, method, "midtread")
    assert codec.bits == PAPER_LAYOUTS[method]
    assert sum(codec.bits) == 8 * EXPECTED_BYTES[method]
    assert codec.encode(transfer).shape == (300, EXPECTED_BYTES[method])
    kinds = [q.kind for q in codec.quantizers]
    assert kinds == (["midtread"] * 5 + ["lloyd-max"] * 4 if method == "M3" else ["midtread"] * 9)


@pytest.mark.parametrize("coefficients", [1, 4])
def test_fewer_bands_keep_the_first_fields(coefficients):
    """With 1 or 2 bands a method keeps its first bands^2 fields (M2: [8] and [8, 6, 6, 6])."""
    codec = design_codec(_random_transfer(200)[:, :coefficients], "M2")
    assert codec.bits == PAPER_LAYOUTS["M2"][:coefficients]


@pytest.mark.parametrize("method, kind, budget", CODECS, ids=CODEC_IDS)
def test_metadata_through_json_rebuilds_the_same_codec(real_transfer, method, kind, budget):
    """as_metadata -> JSON text -> codec_from_metadata gives a codec that packs the same bytes and decodes
    them to the same floats, bit for bit (what a .blend or a glTF carries is the whole codec)."""
    codec = design_codec(real_transfer, method, kind, budget)
    rebuilt = codec_from_metadata(json.loads(json.dumps(codec.as_metadata())))
    packed = codec.encode(real_transfer)
    assert np.array_equal(rebuilt.encode(real_transfer), packed)
    assert np.array_equal(rebuilt.decode(packed), codec.decode(packed))
    assert rebuilt.bits == codec.bits and rebuilt.method == codec.method


# --------------------------------------------------------------------------- degenerate input

@pytest.mark.parametrize("method, kind, budget", CODECS, ids=CODEC_IDS)
def test_constant_and_one_vertex_meshes_decode_exactly(method, kind, budget):
    """A coefficient with zero range decodes exactly, whatever its bits (auto may give it 0); a mesh of one
    vertex has only such coefficients, so it decodes exactly and its PSNR is infinite."""
    transfer = _random_transfer(400)
    transfer[:, [0, 4]] = [0.7, -0.25]
    _, decoded = _round_trip(transfer, method, kind, budget)
    assert np.array_equal(decoded[:, [0, 4]], transfer[:, [0, 4]])
    one = _random_transfer(1, seed=3)
    codec, decoded = _round_trip(one, method, kind, budget)
    assert np.array_equal(decoded, one)
    figures = coefficient_errors(one, decoded)
    assert figures["max_abs_error"] == 0.0 and figures["coefficient_psnr"] == math.inf


@pytest.mark.parametrize("method, kind, budget", CODECS, ids=CODEC_IDS)
def test_near_constant_and_skewed_columns_stay_within_bounds(method, kind, budget):
    """Columns of range 1e-12 (at 0.5 and at 0), and columns mostly 0 with a few 1e6, stay within their
    bounds for every method; the bounds scale with the range, so a wrong level shows at any scale."""
    rng = np.random.default_rng(5)
    transfer = _random_transfer(500)
    transfer[:, 1] = 0.5 + 1e-12 * rng.random(500)
    transfer[:, 2] = 1e-12 * rng.random(500)
    transfer[:, 3] = 0.0
    transfer[rng.choice(500, 4, replace=False), 3] = 1e6
    transfer[:, 6] = np.where(rng.random(500) < 0.99, 0.0, 1e6 * rng.random(500))
    codec, decoded = _round_trip(transfer, method, kind, budget)
    _check_bounds(transfer, codec, decoded)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_are_refused(bad):
    """NaN or Inf in the transfer raises ValueError when designing a codec of any method and when encoding
    with an existing codec: nothing is quantized silently."""
    transfer = _random_transfer(100)
    codec = design_codec(transfer, "M2")
    transfer[7, 3] = bad
    for method, kind, budget in CODECS:
        with pytest.raises(ValueError, match="NaN or Inf"):
            design_codec(transfer, method, kind, budget)
    with pytest.raises(ValueError, match="NaN or Inf"):
        codec.encode(transfer)


def test_bad_shapes_and_settings_are_refused():
    """More than 9 coefficients, an empty mesh, a column count that does not match the codec, unknown
    methods, quantizers and budgets raise ValueError; a quantized method refuses 4 bands, float accepts."""
    transfer = _random_transfer(50)
    with pytest.raises(ValueError, match="at most 3 bands"):
        design_codec(np.zeros((5, 16)), "M1")
    with pytest.raises(ValueError, match="transfer must be"):
        design_codec(np.zeros((0, 9)), "M1")
    with pytest.raises(ValueError, match="transfer must be"):
        design_codec(transfer, "M2").encode(transfer[:, :4])
    with pytest.raises(ValueError, match="method"):
        CompressionSettings("M5")
    with pytest.raises(ValueError, match="quantizer"):
        CompressionSettings("M2", "lloyd")
    with pytest.raises(ValueError, match="budget"):
        CompressionSettings("auto", budget=40)
    with pytest.raises(ValueError, match="budget"):
        design_codec(transfer, "auto", budget=40)
    with pytest.raises(ValueError, match="4 bands need --method float"):
        CompressionSettings("M2").check_bands(4)
    CompressionSettings("float").check_bands(5)


# --------------------------------------------------------------------------- automatic allocation

@pytest.mark.parametrize("budget", [0, 5, 13, 32, 48, 64])
def test_auto_never_exceeds_its_budget(real_transfer, budget):
    """allocate_bits spends at most the budget (fewer when more bits would not help), each field 0 to
    AUTO_MAX_FIELD_BITS; on random columns and on baked transfer."""
    for transfer in (_random_transfer(400), real_transfer):
        bits, quantizers = allocate_bits(transfer, budget)
        assert sum(bits) <= budget
        assert all(0 <= b <= compression.AUTO_MAX_FIELD_BITS for b in bits)
        assert [q.bits for q in quantizers] == bits


@pytest.mark.parametrize("budget, rivals", [(48, ["M2", "M3"]), (32, ["M4"])])
def test_auto_is_at_least_as_good_as_the_seeds_layouts(real_transfer, budget, rivals):
    """Ko & Ko's layouts with either uniform kind (and M3's Lloyd-Max) are points the exact DP could choose,
    so auto48's coefficient PSNR is >= M2's and M3's, auto32's >= M4's, on baked transfer."""
    _, decoded = _round_trip(real_transfer, "auto", "midrise", budget)
    auto = coefficient_errors(real_transfer, decoded)["coefficient_psnr"]
    for method in rivals:
        for kind in ("midrise", "midtread"):
            _, decoded = _round_trip(real_transfer, method, kind, budget)
            assert auto >= coefficient_errors(real_transfer, decoded)["coefficient_psnr"] - PSNR_SLACK_DB, method


def _distortions(transfer, max_bits):
    return [[best_quantizer(transfer[:, j], b)[1] for b in range(max_bits + 1)] for j in range(transfer.shape[1])]


def _greedy(table, budget):
    """One bit at a time to the coefficient whose distortion falls most (optimal only for convex tables)."""
    bits = [0] * len(table)
    for _ in range(budget):
        gains = [row[b] - row[b + 1] if b + 1 < len(row) else -math.inf for row, b in zip(table, bits)]
        j = int(np.argmax(gains))
        if gains[j] <= 0:
            break
        bits[j] += 1
    return bits


def _total(table, bits):
    return sum(row[b] for row, b in zip(table, bits))


#: Two coefficients for which greedy is not optimal. A: clusters at 0.39, 0.42, 0.5, 0.55 (and single 0
#: and 1): one bit barely helps (0.0285 -> 0.0192), two bits resolve the clusters (-> 0.0004), so its
#: distortion is not convex in bits. B: falls fast (0.167 -> 0.0115 -> 0.0002). Budget 3: greedy gives B
#: two bits and A one (0.0194); the best is A two, B one (0.0119).
NON_CONVEX_A = np.repeat([0.0, 0.39, 0.42, 0.5, 0.55, 1.0], [1, 11, 10, 18, 16, 5])
NON_CONVEX_B = np.repeat([0.0, 0.041, 0.27, 0.813, 1.0], [13, 14, 12, 14, 8])
NON_CONVEX_BUDGET, NON_CONVEX_MAX_BITS = 3, 3
#: Greedy's total distortion exceeds the DP's by 60% here; a third is far outside rounding.
GREEDY_EXCESS = 1.3


def test_dp_beats_greedy_where_a_distortion_is_not_convex():
    """Where a coefficient's distortion is not convex in bits (its second bit gains more than its first),
    greedy allocation is not optimal; the DP's total distortion is lower than greedy's and equals the best
    over every allocation."""
    transfer = np.stack([NON_CONVEX_A, NON_CONVEX_B], axis=1)
    table = _distortions(transfer, NON_CONVEX_MAX_BITS)
    a = table[0]
    assert a[1] - a[2] > a[0] - a[1], "the example must be non-convex for the test to mean anything"
    bits, _ = allocate_bits(transfer, NON_CONVEX_BUDGET, max_field_bits=NON_CONVEX_MAX_BITS)
    greedy = _greedy(table, NON_CONVEX_BUDGET)
    assert _total(table, greedy) > GREEDY_EXCESS * _total(table, bits)
    assert bits == [2, 1] and greedy == [1, 2]


@pytest.mark.parametrize("budget", [0, 2, 5, 9])
def test_dp_equals_brute_force(budget):
    """On three random columns with up to 4 bits each, the DP's allocation has the least total distortion of
    all 125 allocations within the budget."""
    transfer = _random_transfer(300, seed=budget)[:, [2, 4, 7]]
    table = _distortions(transfer, 4)
    bits, _ = allocate_bits(transfer, budget, max_field_bits=4)
    best = min(_total(table, c) for c in itertools.product(range(5), repeat=3) if sum(c) <= budget)
    assert sum(bits) <= budget
    assert _total(table, bits) == pytest.approx(best, rel=1e-12)


# --------------------------------------------------------------------------- the figures' definitions

#: An 8-bit mid-rise quantizer of evenly spread values: error uniform over a step, so the PSNR against the
#: range is 10 log10(12 (2^8 - 1)^2) = 58.88 dB; 100,001 values match it to 1e-3 dB.
EVEN_PSNR_TOLERANCE_DB = 1e-3


def test_coefficient_psnr_of_evenly_spread_values_is_the_textbook_figure():
    """10 log10(range^2 / MSE) of 8-bit mid-rise on evenly spread values is 10 log10(12 * 255^2) = 58.9 dB,
    per coefficient and pooled (the pooled figure is 10 log10 of 1 / mean(MSE_k / range_k^2))."""
    values = np.linspace(-1, 2, 100_001)
    transfer = np.stack([values, 0.1 * values], axis=1)
    codec = design_codec(transfer, "M1")
    figures = coefficient_errors(transfer, codec.decode(codec.encode(transfer)))
    expected = 10 * math.log10(12 * 255 ** 2)
    assert figures["psnr_by_coefficient"] == pytest.approx([expected] * 2, abs=EVEN_PSNR_TOLERANCE_DB)
    assert figures["coefficient_psnr"] == pytest.approx(expected, abs=EVEN_PSNR_TOLERANCE_DB)
    normalised = np.array(figures["mse"]) / np.array(figures["range"]) ** 2
    assert figures["coefficient_psnr"] == pytest.approx(-10 * math.log10(normalised.mean()), rel=1e-12)


def test_shaded_errors_under_a_constant_light_are_the_dc_errors():
    """Under a light with only L_00 (luminance c), E = c T_0, so the shaded RMS and max % are those of T_0's
    error over max |T_0|, and the shaded PSNR is 20 log10(max E / RMS error); the other coefficients'
    errors do not count."""
    rng = np.random.default_rng(2)
    t = rng.uniform(0.1, 0.9, (200, 4))
    d = t + rng.normal(0, 1e-3, t.shape)
    light = np.zeros((4, 3))
    light[0] = [2.0, 2.0, 2.0]                      # luminance weights sum to 1: c = 2
    e = shaded_errors(t, d, light)
    error = 2 * (d[:, 0] - t[:, 0])
    peak = 2 * np.abs(t[:, 0]).max()
    rms = np.sqrt(np.mean(error ** 2))
    assert e["shaded_rms_percent"] == pytest.approx(100 * rms / peak, rel=1e-12)
    assert e["shaded_max_percent"] == pytest.approx(100 * np.abs(error).max() / peak, rel=1e-12)
    assert e["shaded_psnr"] == pytest.approx(20 * math.log10(peak / rms), rel=1e-12)


def test_energy_shares_sum_to_one_and_follow_the_squares():
    """The energy of coefficient k is sum_v T_k^2 over sum_v sum_k T_k^2: shares add to 1, and a column
    doubled carries 4 times the energy."""
    t = np.random.default_rng(1).normal(0, 1, (300, 9))
    t[:, 3] = 2 * t[:, 2]
    shares = np.array(energy_by_coefficient(t))
    assert shares.sum() == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(shares, (t ** 2).sum(0) / (t ** 2).sum(), rtol=1e-12)
    assert shares[3] == pytest.approx(4 * shares[2], rel=1e-12)


def test_negative_irradiance_share_counts_rows_with_any_negative_channel():
    """Known answer: one of four rows goes negative in blue only, so the share is 1/4; a light
    with L_00 alone and T_0 >= 0 gives 0."""
    from shprt_addon.core.codec.metrics import negative_irradiance_share
    light = np.zeros((4, 3))
    light[0] = [1.0, 1.0, 1.0]
    light[1] = [0.0, 0.0, 2.0]                    # only blue sees coefficient 1
    transfer = np.array([[1.0, 0.0, 0, 0], [1.0, 0.4, 0, 0], [1.0, -0.4, 0, 0], [1.0, -0.6, 0, 0]])
    assert negative_irradiance_share(transfer, light) == 0.25
    assert negative_irradiance_share(np.abs(transfer[:, :1]), light) == 0.0
    assert negative_irradiance_share(np.zeros((0, 4)), light) == 0.0

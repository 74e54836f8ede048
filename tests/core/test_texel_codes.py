"""A texel bake's codes in bounded memory (core/texels/texel_codes.py) against the vertex bake's way,
every value at once (Codec.encode of all rows, metrics.coefficient_errors / shaded_errors)."""

import numpy as np
import pytest

from shprt_addon.core.codec.compression import CompressionSettings
from shprt_addon.core.codec.metrics import coefficient_errors, shaded_errors
from shprt_addon.core.texels.texel_codes import design_transfer, encode_in_blocks

#: The figures gathered block by block against numpy's whole-array means: summation order only.
FIGURE_TOLERANCE = 1e-9
#: Small limits and blocks so that a few thousand rows exercise the sampled design and many blocks.
LIMIT, BLOCK, ROWS = 1000, 700, 5000
#: A Lloyd-Max design on 1000 of 5000 values quantizes them within this factor of the MSE of a
#: design on all 5000 (measured 1.0-1.1 here): the same distribution, fewer draws.
LLOYD_MAX_SLACK = 1.25


def transfer(rows=ROWS, seed=3):
    """(rows, 9) float64: a shadowed-looking transfer (T_0 in [0, 0.9], higher bands smaller), float32-exact
    like the maps' values."""
    rng = np.random.default_rng(seed)
    t = rng.normal(size=(rows, 9)) * np.array([0.3, 0.2, 0.2, 0.2, 0.1, 0.1, 0.1, 0.1, 0.1])
    t[:, 0] = rng.uniform(0.0, 0.9, rows)
    return t.astype(np.float32).astype(np.float64)


def light():
    rows = np.zeros((9, 3))
    rows[0], rows[2], rows[5] = 1.0, 0.5, 0.2
    return rows


def reader(t):
    return lambda positions: t[positions]


def test_every_texel_is_the_design_set_up_to_the_limit():
    t = transfer(rows=LIMIT)
    assert np.array_equal(design_transfer(reader(t), LIMIT, limit=LIMIT, block=BLOCK), t)


def test_a_sampled_design_set_keeps_every_coefficients_range():
    t = transfer()
    design = design_transfer(reader(t), ROWS, limit=LIMIT, block=BLOCK)
    assert LIMIT <= design.shape[0] <= LIMIT + 18
    assert np.array_equal(design.min(axis=0), t.min(axis=0)) and np.array_equal(design.max(axis=0), t.max(axis=0))


@pytest.mark.parametrize("method", ["M1", "M2", "M4"])
def test_uniform_methods_give_the_codes_of_a_design_on_every_texel(method):
    """Uniform quantizers depend on the range alone, so the sampled design changes no code."""
    t = transfer()
    settings = CompressionSettings(method)
    whole = settings.design(t, light())
    sampled = settings.design(design_transfer(reader(t), ROWS, limit=LIMIT, block=BLOCK), light())
    codes, figures = encode_in_blocks(reader(t), ROWS, sampled, light(), block=BLOCK)
    assert np.array_equal(codes, whole.encode(t))
    decoded = whole.decode(whole.encode(t))
    expected = coefficient_errors(t, decoded)
    expected.update(shaded_errors(t, decoded, light()))
    for key in ("mse", "range", "max_abs_error", "coefficient_psnr", "shaded_rms_percent", "shaded_max_percent",
                "shaded_psnr"):
        np.testing.assert_allclose(figures[key], expected[key], rtol=FIGURE_TOLERANCE, err_msg=key)
    assert figures["exact"] is False


def test_m3_changes_only_its_lloyd_max_fields():
    """M3's coefficients 5-8 are Lloyd-Max, designed on a sample drawn from the design set: their levels may
    move; coefficients 0-4 (uniform) decode exactly as from a design on every texel."""
    t = transfer()
    whole = CompressionSettings("M3").design(t)
    sampled = CompressionSettings("M3").design(design_transfer(reader(t), ROWS, limit=LIMIT, block=BLOCK))
    codes, _ = encode_in_blocks(reader(t), ROWS, sampled, block=BLOCK)
    ours, theirs = sampled.decode(codes), whole.decode(whole.encode(t))
    assert np.array_equal(ours[:, :5], theirs[:, :5])
    # Both Lloyd-Max designs quantize about equally well (the same distribution, 2^16 draws or all).
    mse_ours = np.mean((ours[:, 5:] - t[:, 5:]) ** 2, axis=0)
    mse_theirs = np.mean((theirs[:, 5:] - t[:, 5:]) ** 2, axis=0)
    assert np.all(mse_ours < LLOYD_MAX_SLACK * mse_theirs)


def test_no_light_gives_no_shaded_figures():
    t = transfer(rows=300)
    codec = CompressionSettings("M2").design(t)
    _, figures = encode_in_blocks(reader(t), 300, codec, None, block=BLOCK)
    assert figures["shaded_psnr"] is None and figures["shaded_rms_percent"] is None

"""RGB transfer codecs (core/codec/rgb_codecs.py): sizes, exact cases, and that the 5,6,5 colour helps."""

import numpy as np
import pytest

from shprt_addon.core.codec.rgb_codecs import RGB_SCHEMES, encode_rgb, quantize_uniform, rgb_shaded_error


def transfer_rgb(seed=0, count=2000):
    rng = np.random.default_rng(seed)
    grey = rng.normal(size=(count, 9)) * np.linspace(1, 0.1, 9)
    grey[:, 0] = np.abs(grey[:, 0]) + 0.5
    tint = 1 + 0.3 * rng.uniform(size=(count, 1, 3))
    return grey[:, :, None] * tint + 0.01 * rng.normal(size=(count, 9, 3))


@pytest.mark.parametrize("scheme, size", [("3x48", 18), ("3x32", 12), ("48+565", 8)])
def test_sizes_and_shapes(scheme, size):
    t = transfer_rgb()
    got, decoded = encode_rgb(t, scheme)
    assert got == size and decoded.shape == t.shape and np.all(np.isfinite(decoded))


def test_errors_order_as_the_bits_do_and_the_colour_is_fitted():
    t = transfer_rgb()
    light = np.abs(np.random.default_rng(1).normal(size=(9, 3)))
    errors = {s: rgb_shaded_error(t, encode_rgb(t, s)[1], light) for s in RGB_SCHEMES}
    assert errors["3x48"] < errors["3x32"]
    # A grey-only 48-bit base (no colour) is worse than the fitted colour on tinted transfer.
    _, grey = encode_rgb(np.repeat(t.mean(axis=2, keepdims=True), 3, axis=2), "3x48")
    assert errors["48+565"] < rgb_shaded_error(t, grey, light)


def test_the_fitted_colour_does_at_least_as_well_as_the_true_tint():
    """T_c = a_c T: the base scaled by the true tint is one choice of colour; the least-squares fit
    to the decoded base does no worse, up to the colour's own rounding."""
    tint = np.array([0.9, 0.5, 0.2])
    t = transfer_rgb()[:, :, :1] * tint
    light = np.abs(np.random.default_rng(1).normal(size=(9, 3)))
    _, decoded = encode_rgb(t, "48+565")
    _, base = encode_rgb(np.repeat(t.mean(axis=2, keepdims=True), 3, axis=2), "3x48")
    true_tint = base[:, :, :1] * (tint / tint.mean())
    assert rgb_shaded_error(t, decoded, light) <= 1.05 * rgb_shaded_error(t, true_tint, light)


def test_uniform_quantizer_levels_cover_the_range():
    values = np.linspace(0.5, 1.5, 101)
    rounded, levels = quantize_uniform(values, 5)
    assert levels.size == 32 and np.all(np.abs(rounded - values) <= (1.0 / 32) / 2 + 1e-12)

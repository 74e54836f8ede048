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
    # Mid-rise: 31 steps over the range, both ends exact.
    assert levels.size == 32 and levels[0] == 0.5 and levels[-1] == 1.5
    assert np.all(np.abs(rounded - values) <= (1.0 / 31) / 2 + 1e-12)


# --- the stored codecs (RGBCodec): streams, the slow twin, the method mapping ----------------

from shprt_addon.core.codec.compression import CompressionSettings  # noqa: E402
from shprt_addon.core.codec.rgb_codecs import (RGB_CODECS, STREAMS, channel_settings,  # noqa: E402
                                               design_rgb_codec, rgb_codec_from_metadata)
from shprt_addon.reference.rgb_codecs_reference import decode_reference, encode_reference  # noqa: E402

#: Vertices the one-at-a-time reference runs over (it is slow).
REFERENCE_VERTICES = 150


@pytest.mark.parametrize("name", RGB_CODECS)
@pytest.mark.parametrize("method", ["M2", "M3", "M4", "auto"])
def test_the_fast_codec_equals_the_one_vertex_reference(name, method):
    t = transfer_rgb(seed=3)
    codec = design_rgb_codec(t, name, CompressionSettings(method))
    part = t[:REFERENCE_VERTICES]
    fast = codec.encode(part)
    slow = encode_reference(codec, part)
    assert list(fast) == list(STREAMS[name])
    for stream in fast:
        np.testing.assert_array_equal(fast[stream], slow[stream])
    np.testing.assert_array_equal(codec.decode(fast), decode_reference(codec, fast))


@pytest.mark.parametrize("name, streams, sizes", [("3x48", "RGB", 6), ("3x32", "RGB", 4), ("48+565", "M", 8)])
def test_streams_and_their_bytes(name, streams, sizes):
    codec = design_rgb_codec(transfer_rgb(), name)
    assert tuple(codec.encode(transfer_rgb()[:5])) == tuple(streams)
    assert all(codec.stream_bytes(s) == sizes for s in streams)
    assert codec.bytes_per_vertex == sizes * len(streams)


@pytest.mark.parametrize("name", RGB_CODECS)
def test_the_metadata_rebuilds_the_same_decoder(name):
    t = transfer_rgb(seed=5)
    codec = design_rgb_codec(t, name, CompressionSettings("auto", budget=64))
    codes = codec.encode(t)
    again = rgb_codec_from_metadata(codec.as_metadata())
    np.testing.assert_array_equal(again.decode(codes), codec.decode(codes))
    for stream, packed in again.encode(t).items():
        np.testing.assert_array_equal(packed, codes[stream])


def test_a_constant_tint_is_recovered_by_the_colour():
    """T_c = a_c T with a grey base the 48-bit method holds closely: decoded channels keep the ratios
    a_R : a_G : a_B to within the colour's step."""
    tint = np.array([1.0, 0.5, 0.25])
    t = transfer_rgb()[:, :, :1] * tint
    codec = design_rgb_codec(t, "48+565")
    decoded = codec.decode(codec.encode(t))
    ratio = decoded[:, 0, :] / decoded[:, 0, :1]
    # Each scale is off by at most half its step; the ratio of two by about a step over the smallest R scale.
    allowed = max(q.step for q in codec.colour) / codec.colour[0].levels[0]
    assert allowed < 0.05
    np.testing.assert_allclose(ratio, np.broadcast_to(tint, ratio.shape), atol=allowed)


@pytest.mark.parametrize("method, name, expected", [
    ("M2", "3x48", ("M2", 48)), ("M3", "3x48", ("M3", 48)), ("M1", "3x48", ("M2", 48)), ("M4", "3x48", ("M2", 48)),
    ("M4", "3x32", ("M4", 32)), ("M2", "3x32", ("M4", 32)), ("M3", "48+565", ("M3", 48)),
    ("auto", "3x48", ("auto", 48)), ("auto", "3x32", ("auto", 32)), ("auto", "48+565", ("auto", 48))])
def test_the_bake_method_maps_to_the_codecs_size(method, name, expected):
    settings = channel_settings(CompressionSettings(method, "midtread", budget=64), name)
    assert (settings.method, settings.budget) == expected and settings.quantizer == "midtread"


def test_an_unknown_codec_is_refused_by_name():
    with pytest.raises(ValueError, match="3x48, 3x32, 48\\+565"):
        design_rgb_codec(transfer_rgb(), "3x16")


@pytest.mark.parametrize("name, size", [("3x48", 12), ("3x32", 9), ("48+565", 6)])
def test_fewer_bands_keep_the_methods_first_fields(name, size):
    """2 bands (4 coefficients): each stream keeps its method's first 4 fields (M2: 8+6+6+6 = 26 bits,
    4 bytes; M4: 5+4+4+4 = 17 bits, 3 bytes; M2 + colour: 42 bits, 6 bytes), and the reference agrees."""
    t = transfer_rgb(seed=9)[:, :4]
    codec = design_rgb_codec(t, name)
    assert codec.bytes_per_vertex == size
    codes = codec.encode(t)
    assert codec.decode(codes).shape == t.shape
    slow = encode_reference(codec, t[:50])
    for stream, packed in codec.encode(t[:50]).items():
        np.testing.assert_array_equal(packed, slow[stream])

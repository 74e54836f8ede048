"""Reading texel maps as a renderer does (core/texels/maps.py): nearest fetch, bilinear filtering clamped
at the borders, and the decoded maps of packed codes."""

import numpy as np

from shprt_addon.core.codec.compression import CompressionSettings
from shprt_addon.core.texels.maps import (decoded_float_maps, float_map_names, nearest_texels, packed_map_bytes,
                                          codes_from_packed_maps, sample_maps_bilinear)

W, H = 4, 3


def ramp_maps():
    """Two float maps (W * H, 4) whose coefficient k at texel (i, j) is k + 10 i + 100 j (linear in i, j)."""
    j, i = np.divmod(np.arange(W * H), W)
    values = np.stack([k + 10.0 * i + 100.0 * j for k in range(6)], axis=1)
    return [np.concatenate([values[:, 3 * m:3 * m + 3], np.ones((W * H, 1))], axis=1).astype(np.float32)
            for m in range(2)], values


def test_nearest_texels_row_zero_at_v_zero_and_edges_clamped():
    uv = np.array([[0.0, 0.0], [0.99, 0.0], [0.3, 0.5], [1.0, 1.0], [-0.2, 1.5]])
    assert nearest_texels(uv, W, H).tolist() == [0, 3, 1 * W + 1, 2 * W + 3, 2 * W + 0]


def test_bilinear_equals_the_texels_at_centres_interpolates_between_and_clamps_beyond():
    maps, values = ramp_maps()
    centres = np.array([[(i + 0.5) / W, (j + 0.5) / H] for j in range(H) for i in range(W)])
    np.testing.assert_allclose(sample_maps_bilinear(maps, W, H, centres, 6), values)
    # Halfway between texels (0, 0) and (1, 1): the mean of the four (the ramp is linear there).
    np.testing.assert_allclose(sample_maps_bilinear(maps, W, H, np.array([[1.0 / W, 1.0 / H]]), 6)[0],
                               values[[0, 1, W, W + 1]].mean(axis=0))
    # Beyond the border centres: the edge texel (clamped), not the far side (no wrapping).
    np.testing.assert_allclose(sample_maps_bilinear(maps, W, H, np.array([[0.0, 0.0], [1.0, 1.0]]), 6),
                               values[[0, W * H - 1]])


def test_decoded_maps_are_the_codecs_decode_in_the_float_maps_layout():
    rng = np.random.default_rng(1)
    t = rng.uniform(-0.5, 1.0, size=(50, 9))
    codec = CompressionSettings("M2").design(t)
    codes = codes_from_packed_maps(packed_map_bytes(codec.encode(t)), codec.bytes_per_vertex)
    maps = decoded_float_maps(codes, codec, 9)
    assert len(maps) == len(float_map_names("x", 9)) == 3
    got = np.concatenate([m[:, :3] for m in maps], axis=1)
    np.testing.assert_array_equal(got, codec.decode(codec.encode(t)).astype(np.float32))
    assert np.all(maps[0][:, 3] == 1.0)

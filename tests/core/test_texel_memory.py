"""A texel bake's memory floor (core/texels/texel_memory.py), checked before the bake."""

from shprt_addon.core.texels.texel_memory import float_map_bytes, memory_refusal

GIB = 2 ** 30


def test_the_float_maps_are_sixteen_bytes_a_map_and_texel_and_four_times_that_with_bounces():
    assert float_map_bytes(1024, 512, 3) == 1024 * 512 * 16 * 3           # 9 coefficients: 3 RGBA maps
    assert float_map_bytes(1024, 512, 5) == 1024 * 512 * 16 * 9           # 25: 9 maps
    assert float_map_bytes(1024, 512, 3, bounces=2) == 4 * float_map_bytes(1024, 512, 3)


def test_a_map_larger_than_memory_is_refused_in_one_line_naming_its_size():
    assert memory_refusal(4096, 4096, 3, available=24 * GIB) is None
    line = memory_refusal(65535, 65535, 3, available=24 * GIB)
    assert "65535 x 65535" in line and "192.0 GiB" in line and "24.0 GiB" in line and "\n" not in line
    assert memory_refusal(65535, 65535, 3, available=None) in (None, memory_refusal(65535, 65535, 3))

"""Why packed-code maps must be fetched without filtering: the error of bilinear filtering codes against
filtering the float transfer, on a texel bake of a sphere on a floor (Smart UV Project).

Bilinear filtering of a float map is exact interpolation of the transfer; the same weights
applied to a code map's bytes give bytes that decode to something else wherever the four
texels' codes differ (a packed field spans bits of two bytes, and a byte's high bits carry
another field). Nearest fetch decodes one texel's code exactly (its quantization error only).
Printed at random surface points, against the float map filtered bilinearly: the RMS error
of the AO (T0 / 0.886227; M1 and M2 store T0 in one whole byte, which filters linearly) and
of all coefficients (bands 1 and 2 have fields that straddle bytes), for the float map
fetched nearest, codes fetched nearest, and codes whose bytes are filtered bilinearly.

Usage: .venv/bin/python benchmarks/measure_texel_filtering.py [--method M2] [--resolution 128]
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "blender"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from shprt_addon.core.bake.transfer import AO_NORMALISER  # noqa: E402
from shprt_addon.core.codec.compression import CompressionSettings, codec_from_metadata  # noqa: E402
from shprt_addon.core.texels.maps import codes_from_packed_maps  # noqa: E402
from shprt_addon.core.texels.normal_maps import sample_bilinear  # noqa: E402
from texel_scenes import image_rgba, smart_unwrap, texel_bake, texel_transfer, uv_grid, uv_sphere, \
    uv_triangles_of  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="M2")
    parser.add_argument("--resolution", type=int, default=128)
    args = parser.parse_args()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    sphere = smart_unwrap(uv_sphere(scene, segments=32, rings=16))
    uv_grid(scene, "floor", segments=2, size=4, location=(0, 0, -0.5))
    size = args.resolution
    texel_bake([sphere], width=size, rays=128, compression=CompressionSettings(args.method))
    codec = codec_from_metadata(sphere.data["shprt_texels"]["codec"].to_dict())
    t, _ = texel_transfer("sphere")
    maps = [np.round(image_rgba(f"sphere_SHPRT_Q{j}") * 255).reshape(size, size, 4)
            for j in range(-(-codec.bytes_per_vertex // 4))]
    # random points inside the UV triangles
    rng = np.random.default_rng(0)
    tris = uv_triangles_of(sphere)
    pick = rng.integers(0, tris.shape[0], 20000)
    r = rng.random((pick.size, 2))
    flip = r.sum(axis=1) > 1
    r[flip] = 1 - r[flip]
    uv = tris[pick, 0] + r[:, :1] * (tris[pick, 1] - tris[pick, 0]) + r[:, 1:] * (tris[pick, 2] - tris[pick, 0])
    reference = sample_bilinear(t, uv)
    nearest_px = np.clip((uv * size).astype(int), 0, size - 1)
    nearest_codes = codes_from_packed_maps([m[nearest_px[:, 1], nearest_px[:, 0]].astype(np.uint8) for m in maps],
                                           codec.bytes_per_vertex)
    nearest = codec.decode(nearest_codes)
    nearest_float = t[nearest_px[:, 1], nearest_px[:, 0]]
    filtered_codes = codes_from_packed_maps([np.clip(np.round(sample_bilinear(m, uv)), 0, 255).astype(np.uint8)
                                             for m in maps], codec.bytes_per_vertex)
    filtered = codec.decode(filtered_codes)
    for label, values in (("float, nearest texel", nearest_float), (f"{args.method} codes, nearest texel", nearest),
                          (f"{args.method} codes, bilinear bytes", filtered)):
        d = values - reference
        ao = d[:, 0] / AO_NORMALISER
        print(f"{label:32s} vs float bilinear: AO RMS {np.sqrt(np.mean(ao ** 2)):.4f}; all coefficients "
              f"RMS {np.sqrt(np.mean(d ** 2)):.4f}, max {np.abs(d).max():.4f}")


if __name__ == "__main__":
    main()

"""Texel bakes with bounces against the vertex bounce bake, and what the bounces cost.

A white UV sphere (48 x 24) over a red floor: the vertex bake with N bounces and the texel
bake with N bounces (256^2 map) read bilinearly at each vertex's UV (away from the seam
columns and the poles), T_0 / pi per channel: the RMS difference of the direct part (T*),
of the RGB total (TR/TG/TB) and of the bounce alone (total - direct). Then the texel bake's
time with 0, 1 and 2 bounces (same process, process CPU time and wall; the vertex gather is
counted in its rays).

With --profile: instead, cProfile of one texel bake with 1 bounce on one worker thread (where its
time goes), the top functions by own time.

Usage: .venv/bin/python benchmarks/measure_texel_bounces.py [--rays 128] [--resolution 256] [--bounces 2] [--profile]
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "blender"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from shprt_addon.blender.scene.attributes import read_rgb_transfer  # noqa: E402
from shprt_addon.core.bake.bounces import BounceSettings  # noqa: E402
from shprt_addon.core.bake.transfer import AO_NORMALISER  # noqa: E402
from shprt_addon.core.texels.normal_maps import sample_bilinear  # noqa: E402
from bake_scenes import attribute_array, bake  # noqa: E402
from texel_scenes import image_rgba, sphere_corner_uvs, sphere_over_red_floor, texel_bake  # noqa: E402


def channel_maps(name, suffix):
    return np.concatenate([image_rgba(f"{name}_SHPRT_T{suffix}{i}")[..., :3] for i in range(3)], axis=2)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=128)
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--bounces", type=int, default=2)
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    sphere, _ = sphere_over_red_floor(scene)
    if args.profile:
        import cProfile
        import pstats
        profile = cProfile.Profile()
        profile.enable()
        texel_bake([sphere], width=args.resolution, rays=args.rays, bounces=BounceSettings(1), workers=1)
        profile.disable()
        pstats.Stats(profile).sort_stats("tottime").print_stats(8)
        return
    bake([sphere], rays=args.rays, bounces=BounceSettings(args.bounces))
    vertex_direct = attribute_array(sphere.data, "SHPRT_T0")[:, 0].astype(np.float64) / AO_NORMALISER
    vertex_total = read_rgb_transfer(sphere.data, 3)[:, 0, :] / AO_NORMALISER
    uv, corners, inner = sphere_corner_uvs(sphere)
    timings = {}
    for bounces in sorted({0, 1, args.bounces}):
        cpu, wall = time.process_time(), time.perf_counter()
        result = texel_bake([sphere], width=args.resolution, rays=args.rays, bounces=BounceSettings(bounces))
        timings[bounces] = (time.process_time() - cpu, time.perf_counter() - wall, result.rays)
        if bounces != args.bounces:
            continue
        direct = sample_bilinear(image_rgba("sphere_SHPRT_T0")[..., :1].astype(np.float64) / AO_NORMALISER, uv)[:, 0]
        total = np.stack([sample_bilinear(channel_maps("sphere", c)[..., :1].astype(np.float64) / AO_NORMALISER,
                                          uv)[:, 0] for c in "RGB"], axis=1)
        v = corners[inner]
        d = direct[inner] - vertex_direct[v]
        t = total[inner] - vertex_total[v]
        b = (total[inner] - direct[inner, None]) - (vertex_total[v] - vertex_direct[v, None])
        rms = lambda x: np.sqrt(np.mean(x ** 2, axis=0))
        bounce_size = (vertex_total - vertex_direct[:, None])[v]
        print(f"{inner.sum()} corners, {args.rays} rays, {args.resolution}^2, {args.bounces} bounces; T_0 / pi:")
        print(f"  direct RMS {rms(d):.4f} (max {np.abs(d).max():.4f})")
        print(f"  RGB total RMS R {rms(t)[0]:.4f} G {rms(t)[1]:.4f} B {rms(t)[2]:.4f} (max {np.abs(t).max():.4f})")
        print(f"  bounce alone RMS R {rms(b)[0]:.4f} G {rms(b)[1]:.4f} B {rms(b)[2]:.4f}; bounce mean "
              f"R {bounce_size[:, 0].mean():.4f} G {bounce_size[:, 1].mean():.4f} B {bounce_size[:, 2].mean():.4f}")
    for bounces, (cpu, wall, rays) in timings.items():
        print(f"  texel bake, {bounces} bounces: {wall:.2f} s wall, {cpu:.2f} s CPU (all threads), {rays:,} rays")


if __name__ == "__main__":
    main()

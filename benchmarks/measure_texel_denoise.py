"""How much ``bake --target texels --denoise`` brings texel maps nearer their converged values.

Scene: Suzanne subdivided twice, unwrapped by Smart UV Project (separate islands with margins),
resting on a plane; her maps at ``--resolution`` texels. For each ray count, the AO (T_0 /
0.886227) of every covered texel, baked with and without --denoise, against a reference of two
``--reference-rays`` bakes with different seeds (the reference's own noise removed in quadrature,
as the equal-error benchmark does), and the plain ray count that reaches the denoised error
(interpolated log-log between the plain rows).

Usage: .venv/bin/python benchmarks/measure_texel_denoise.py [--resolution 128] [--reference-rays 2048] [--json OUT]
"""

import argparse
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.texel_bake import bake_texels  # noqa: E402
from shprt_addon.core.bake.transfer import AO_NORMALISER, TransferSettings  # noqa: E402
from shprt_addon.core.texels.texel_settings import TexelSettings  # noqa: E402

RAYS = [16, 32, 64, 128, 256]


def smart_unwrap(obj):
    bpy.context.view_layer.objects.active = obj
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.uv.smart_project(island_margin=0.02)
    bpy.ops.object.mode_set(mode='OBJECT')


def texel_ao(obj, resolution, rays, seed=0, denoise=False):
    """(covered texels,) AO of obj's T0 map and the covered mask (h * w,)."""
    settings = TransferSettings(bands=3, rays=rays, seed=seed)
    bake_texels([obj], bpy.context.evaluated_depsgraph_get(), settings,
                TexelSettings(resolution, resolution, None, 4, 0), denoise=denoise)
    image = bpy.data.images[f"{obj.name}_SHPRT_T0"]
    pixels = np.empty(resolution * resolution * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(-1, 4)
    return pixels[:, 0].astype(np.float64) / AO_NORMALISER, pixels[:, 3] > 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=128)
    parser.add_argument("--reference-rays", type=int, default=2048)
    parser.add_argument("--json")
    args = parser.parse_args()
    suzanne, _ground = suzanne_on_plane(2)
    smart_unwrap(suzanne)
    first, covered = texel_ao(suzanne, args.resolution, args.reference_rays, seed=101)
    second, _ = texel_ao(suzanne, args.resolution, args.reference_rays, seed=202)
    reference = 0.5 * (first + second)[covered]
    noise = 0.5 * float(np.sqrt(np.mean((first - second)[covered] ** 2)))
    print(f"Suzanne (2 levels): {int(covered.sum()):,} covered texels of {args.resolution}^2; reference "
          f"{args.reference_rays} rays x 2, own noise {noise:.4f}")

    def rmse(ao):
        raw = float(np.sqrt(np.mean((ao[covered] - reference) ** 2)))
        return math.sqrt(max(raw * raw - noise * noise, 0.0))

    rows = []
    for rays in RAYS:
        plain, denoised = rmse(texel_ao(suzanne, args.resolution, rays)[0]), \
            rmse(texel_ao(suzanne, args.resolution, rays, denoise=True)[0])
        rows.append({"rays": rays, "plain": plain, "denoised": denoised})
    for row in rows:
        # The plain rays that reach the denoised error, log-log between the plain rows around it.
        equal = None
        for a, b in zip(rows[:-1], rows[1:]):
            if b["plain"] <= row["denoised"] <= a["plain"]:
                f = math.log(row["denoised"] / a["plain"]) / math.log(b["plain"] / a["plain"])
                equal = a["rays"] * (b["rays"] / a["rays"]) ** f
        row["plain_rays_for_the_same_error"] = equal
        print(f"  {row['rays']:>4} rays: AO RMSE {row['plain']:.4f}, with --denoise {row['denoised']:.4f}"
              + (f" (plain needs {equal:.0f} rays: {equal / row['rays']:.2f}x)" if equal else ""))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"resolution": args.resolution, "covered_texels": int(covered.sum()),
                       "reference_rays": args.reference_rays, "reference_noise": noise, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()

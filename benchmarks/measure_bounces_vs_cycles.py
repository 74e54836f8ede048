"""Issue 14's agreement figures: shprt's E_c / pi with N bounces against Cycles' full diffuse bake.

The scenes of tests/blender/test_bake_bounces.py (tests/blender/bounce_scenes.py: a box with a
red wall facing in and a green wall facing out around a white ball, and a white ball on an
orange plane), lit by the band-limited SH world (tests/blender/validation_scenes.py). For
every shprt N and Cycles N (max_bounces = diffuse_bounces = N, DIFFUSE bake, DIRECT +
INDIRECT, no COLOR), the mean difference per channel in % of Cycles' mean: the diagonal is
where the two count bounces alike. Then, per N, RMS and bias per channel of each baked
object, and two seeds of each renderer for their noise.

Usage: .venv/bin/python benchmarks/measure_bounces_vs_cycles.py [--samples 256] [--rays 512]
       [--max-bounces 3] [--segments 24] [--json OUT.json]
"""

import argparse
import json
import math
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "tests", "blender"))

import bpy  # noqa: E402,F401
import validation_scenes as vs  # noqa: E402
from bake_scenes import bake, reset_blender, transfer_of  # noqa: E402
from bounce_scenes import coloured_box, cycles_full_diffuse, full_diffuse_settings, mesh_on_coloured_plane  # noqa: E402
from world_scenes import environment_world, float_image  # noqa: E402
from shprt_addon.blender.scene.attributes import read_rgb_transfer  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.bake.bounces import BounceSettings  # noqa: E402


def irradiance(objects, light, bounces, rays, seed=0):
    if bounces == 0:
        bake(objects, rays=rays, seed=seed)
        return [transfer_of(o.data).astype(float) @ light / math.pi for o in objects]
    bake(objects, rays=rays, seed=seed, bounces=BounceSettings(bounces))
    return [np.einsum("ekc,kc->ec", read_rgb_transfer(o.data, 3), light) / math.pi for o in objects]


def percent(values):
    return [round(100 * float(v), 3) for v in values]


def measure(label, build, args):
    scene = reset_blender()
    environment_world(scene, float_image("sh_world", vs.sh_world_pixels()), interpolation='Closest')
    light = project_world(scene, 3).coefficients
    objects = build(scene)
    ours = {n: irradiance(objects, light, n, args.rays) for n in range(args.max_bounces + 1)}
    ours_seed1 = {n: irradiance(objects, light, n, args.rays, seed=1) for n in range(1, args.max_bounces + 1)}
    out = {"scene": label, "vertices": {o.name: len(o.data.vertices) for o in objects}, "matrix": {}, "per_n": {}}
    for n in range(args.max_bounces + 1):
        full_diffuse_settings(scene, args.samples, n, seed=0)
        cycles = cycles_full_diffuse(scene, objects)
        out["matrix"][n] = {m: {o.name: percent((ours[m][i] - cycles[i]).mean(0) / cycles[i].mean(0))
                                for i, o in enumerate(objects)} for m in ours}
        if n == 0:
            continue
        full_diffuse_settings(scene, args.samples, n, seed=1)
        cycles1 = cycles_full_diffuse(scene, objects)
        rows = {}
        for i, o in enumerate(objects):
            mean = cycles[i].mean()
            d = ours[n][i] - cycles[i]
            rows[o.name] = {"rms_percent": round(100 * float(np.sqrt(np.mean(d ** 2)) / mean), 3),
                            "bias_percent_rgb": percent(d.mean(0) / cycles[i].mean(0)),
                            "cycles_sigma_percent": round(100 * float(np.sqrt(np.mean((cycles[i] - cycles1[i]) ** 2) / 2)
                                                                      / mean), 3),
                            "shprt_sigma_percent": round(100 * float(np.sqrt(np.mean((ours[n][i] - ours_seed1[n][i]) ** 2)
                                                                     / 2) / mean), 3),
                            "two_seed_bias_percent_rgb": percent(((ours[n][i] + ours_seed1[n][i]) / 2
                                                                  - (cycles[i] + cycles1[i]) / 2).mean(0)
                                                                 / cycles[i].mean(0))}
        out["per_n"][n] = rows
        print(label, n, json.dumps(rows), flush=True)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=256)
    parser.add_argument("--rays", type=int, default=512)
    parser.add_argument("--max-bounces", type=int, default=3)
    parser.add_argument("--segments", type=int, default=24)
    parser.add_argument("--json")
    args = parser.parse_args()
    results = [measure("box", lambda s: list(coloured_box(s, segments=args.segments)[:2]), args),
               measure("plane", lambda s: list(mesh_on_coloured_plane(s, segments=args.segments)), args)]
    print(json.dumps(results, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()

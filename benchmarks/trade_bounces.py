"""The trade's bounces axis (issue 14): shprt with 0..3 bounces against Cycles' full diffuse light.

The scenes of benchmarks/trade.py (the bundled sample scene under its courtyard world, the
Stanford bunny under forest.exr and the armadillo under courtyard.exr, each on a grey
ground), their materials as they are (the sample scene's Principled BSDFs, the scans and
grounds without a material: Cycles' default 0.8 grey). The reference is Cycles' DIFFUSE
vertex bake with DIRECT + INDIRECT and no COLOR, 8 diffuse bounces (max_bounces =
diffuse_bounces = 8, nothing else bounces: bounce_scenes.full_diffuse_settings), E / pi,
baked twice with two seeds at half the samples each: their mean is the reference, half their
RMS difference its own noise.

Per scene, bounces N = 0..3 and storage, the shaded error E_c / pi = sum_k L_k,c T_k,c / pi of
the measured objects' vertices under the world's 9-coefficient light (so the error includes the
light's truncation to 3 bands): luminance RMS and bias in % of Cycles' mean luminance, and the
worst channel's RMS. Storage: N = 0 the direct float transfer (36 bytes a vertex); N >= 1 the RGB
float transfer (108 bytes) and the RGB codecs of core/codec/rgb_codecs.py (3x48: 18, 3x32: 12,
48+565: 8 bytes), each designed per mesh as a bake would. Also the bake's seconds (a shared
machine: noisy) and rays.

Writes docs/trade_bounces.csv (beside trade.csv). A benchmark, not a test.

Usage: .venv/bin/python benchmarks/trade_bounces.py [--samples 512] [--scan-samples 128] [--rays 256] [--max-bounces 3]
       [--scenes sample,bunny,armadillo] [--out docs]
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(REPO, "tests", "blender"))

import bpy  # noqa: E402
import trade  # noqa: E402
from bounce_scenes import cycles_full_diffuse, full_diffuse_settings  # noqa: E402
from shprt_addon.blender.bake.bake_job import BakeJob  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.bake.bounces import BounceSettings  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.core.codec.rgb_codecs import RGB_SCHEMES, encode_rgb  # noqa: E402
from shprt_addon.core.colour import luminance  # noqa: E402

#: Cycles' bounces for "the full diffuse light" (issue 14's Benchmarks).
CYCLES_BOUNCES = 8
FLOAT_BYTES = 4


def cycles_reference(scene, measured, samples):
    """(per-vertex (v, 3) E / pi of all measured objects, its noise (v, 3) sigma estimate, seconds):
    two seeds at samples / 2 each, averaged."""
    start = time.perf_counter()
    runs = []
    for seed in (0, 1):
        full_diffuse_settings(scene, max(1, samples // 2), CYCLES_BOUNCES, seed=seed)
        runs.append(np.concatenate(cycles_full_diffuse(scene, measured)))
    seconds = time.perf_counter() - start
    # The mean of two independent runs has sigma = |a - b| / 2 (in RMS over vertices).
    return (runs[0] + runs[1]) / 2, np.abs(runs[0] - runs[1]) / 2, seconds


def shprt_rgb(objects, measured, bounces, rays, seed=0):
    """({name: (v, 9, 3) RGB transfer per vertex} of the measured objects, seconds, rays traced)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    start = time.perf_counter()
    job = BakeJob(objects, depsgraph, TransferSettings(bands=3, rays=rays, seed=seed),
                  bounces=BounceSettings(bounces))
    try:
        job.run()
        seconds = time.perf_counter() - start
        names = {o.name for o in measured}
        out = {}
        for target, (_, domain, per_element, _), rgb in zip(job.targets, job.writes,
                                                       job.rgb or [None] * len(job.targets)):
            if target.name in names:
                assert domain == "POINT", f"{target.name}: per-corner transfer; Cycles' bake is per vertex"
                out[target.name] = (np.repeat(per_element[:, :, None], 3, axis=2) if rgb is None else rgb)
        return out, seconds, job.rays
    finally:
        job.discard()           # nothing is written: the scene stays as it was


def figures(shaded, reference, mean, cycles_noise):
    """Luminance RMS and bias (% of the mean), that RMS with Cycles' own noise taken out in quadrature
    (what is left is shprt's error and noise), and the worst channel's RMS."""
    difference = shaded - reference
    lum = luminance(difference)
    rms = 100 * float(np.sqrt(np.mean(lum ** 2))) / mean
    return {"irradiance_rms_percent": rms,
            "rms_without_cycles_noise_percent": math.sqrt(max(0.0, rms ** 2 - cycles_noise ** 2)),
            "irradiance_bias_percent": 100 * float(np.mean(lum)) / mean,
            "worst_channel_rms_percent": 100 * float(np.max(np.sqrt(np.mean(difference ** 2, axis=0))
                                                            / np.maximum(reference.mean(axis=0), 1e-12)))}


def storages(bounces, per_object):
    """[(storage name, bytes per vertex, {name: decoded (v, 9, 3)})] for one bake."""
    if bounces == 0:
        return [("float", 9 * FLOAT_BYTES, per_object)]
    out = [("float RGB", 27 * FLOAT_BYTES, per_object)]
    for scheme in RGB_SCHEMES:
        decoded, size = {}, None
        for name, rgb in per_object.items():
            size, decoded[name] = encode_rgb(rgb, scheme)
        out.append((scheme, size, decoded))
    return out


def measure_scene(name, measured, objects, args):
    scene = bpy.context.scene
    light = project_world(scene, 3).coefficients
    vertices = sum(len(o.data.vertices) for o in measured)
    samples = args.samples if name == "sample" else args.scan_samples
    reference, noise, cycles_seconds = cycles_reference(scene, measured, samples)
    mean = float(np.mean(luminance(reference)))
    cycles_noise = 100 * float(np.sqrt(np.mean(luminance(noise) ** 2))) / mean
    print(f"{name}: {vertices:,} measured vertices; Cycles {samples} spp x {CYCLES_BOUNCES} bounces "
          f"in {cycles_seconds:.1f} s, its noise {cycles_noise:.2f}% RMS of the mean", flush=True)
    rows = []
    for bounces in range(args.max_bounces + 1):
        per_object, seconds, rays = shprt_rgb(objects, measured, bounces, args.rays)
        for storage, size, decoded in storages(bounces, per_object):
            shaded = np.concatenate([np.einsum("ekc,kc->ec", decoded[o.name], light) / math.pi for o in measured])
            row = {"scene": name, "bounces": bounces, "storage": storage, "bytes_per_vertex": size,
                   "rays_per_vertex": args.rays, "seconds": seconds, "rays": rays,
                   **figures(shaded, reference, mean, cycles_noise),
                   "cycles_samples": samples, "cycles_bounces": CYCLES_BOUNCES,
                   "cycles_noise_percent": cycles_noise, "cycles_seconds": cycles_seconds, "vertices": vertices}
            rows.append(row)
            print(f"  N={bounces} {storage:>9} {size:>3} B: RMS {row['irradiance_rms_percent']:6.2f}% "
                  f"(less Cycles' noise {row['rms_without_cycles_noise_percent']:6.2f}%) "
                  f"bias {row['irradiance_bias_percent']:+6.2f}% worst channel {row['worst_channel_rms_percent']:6.2f}%"
                  f"  ({seconds:.1f} s, {rays:,} rays)", flush=True)
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=512,
                        help="Cycles samples in all on the sample scene (two seeds, half each)")
    parser.add_argument("--scan-samples", type=int, default=128,
                        help="the same on the bunny and the armadillo (35k and 26k vertices: ~1 minute a seed)")
    parser.add_argument("--rays", type=int, default=256, help="shprt rays per vertex")
    parser.add_argument("--max-bounces", type=int, default=3)
    parser.add_argument("--scenes", default="sample,bunny,armadillo")
    parser.add_argument("--out", default=os.path.join(REPO, "docs"))
    args = parser.parse_args()
    wanted = set(args.scenes.split(","))
    rows = []
    for name, measured, objects in trade.scenes():
        if name in wanted:
            rows += measure_scene(name, measured, objects, args)
    if rows:
        trade.write_csv(rows, os.path.join(args.out, "trade_bounces.csv"))
        print(f"wrote {os.path.join(args.out, 'trade_bounces.csv')}")


if __name__ == "__main__":
    main()

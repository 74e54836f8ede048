"""What the automatic preset and the adaptive stop save, on the sample scene and the bunny.

For targets of 2%, 5% and 10% shaded RMS error (irradiance under the scene's
light, against a 5-band, 2048-ray bake), the automatic preset picks bands, rays and
method from a pilot; this reports its choice, the error it really reaches, and its
cost (rays, seconds, bytes per vertex) beside the fixed default (3 bands, 256 rays,
float). Then the adaptive stop: rays traced and error with and without it.

Usage: .venv/bin/python benchmarks/auto_preset_saving.py [--json OUT]
"""

import argparse
import json
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from trade import scenes  # noqa: E402
from shprt_addon.blender.bake.bake_job import BakeJob  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.bake.auto_preset import bake_transfer_adaptive, choose_preset  # noqa: E402
from shprt_addon.core.codec.compression import CompressionSettings  # noqa: E402
from shprt_addon.core.colour import luminance  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer  # noqa: E402

TARGETS = [2.0, 5.0, 10.0]


def shaded_percent(transfer, light, reference_e):
    e = luminance(transfer @ light[:transfer.shape[1]])
    return 100 * float(np.sqrt(np.mean((e - reference_e) ** 2))) / float(np.mean(np.abs(reference_e)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = []
    for index, (name, measured, objects) in enumerate(scenes()):
        if index > 1:
            break
        job = BakeJob(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=16))
        chosen = [t for t in job.targets if t.name in {o.name for o in measured}]
        points = np.concatenate([t.samples.positions for t in chosen])
        normals = np.concatenate([t.samples.normals for t in chosen])
        lights = {b: project_world(bpy.context.scene, b).coefficients for b in range(1, 6)}
        reference = bake_transfer(points, normals, job.occluder, TransferSettings(bands=5, rays=2048, seed=9))
        reference_e = luminance(reference @ lights[5])

        def cost_and_error(bands, rays, method, budget):
            start = time.perf_counter()
            t = bake_transfer(points, normals, job.occluder, TransferSettings(bands=bands, rays=rays))
            seconds = time.perf_counter() - start
            size = 4 * bands * bands
            if method != "float":
                codec = CompressionSettings(method, "midrise", budget or 48).design(t)
                t, size = codec.decode(codec.encode(t)), codec.bytes_per_vertex
            return seconds, size, shaded_percent(t, lights[bands], reference_e)

        default = cost_and_error(3, 256, "float", None)
        print(f"{name}: {len(points):,} points; default (3 bands, 256 rays, float): {default[0]:.2f} s, "
              f"{default[1]} B/vertex, error {default[2]:.2f}%")
        for target in TARGETS:
            start = time.perf_counter()
            preset = choose_preset(points, normals, job.occluder, lights, target)
            pilot_seconds = time.perf_counter() - start
            seconds, size, error = cost_and_error(preset["bands"], preset["rays"], preset["method"], preset["budget"])
            rows.append({"scene": name, "target_percent": target, **{k: preset[k] for k in ("bands", "rays", "method", "budget")},
                         "pilot_seconds": pilot_seconds, "seconds": seconds, "bytes_per_vertex": size,
                         "error_percent": error, "default_seconds": default[0], "default_bytes": default[1],
                         "default_error_percent": default[2]})
            print(f"  target {target:4.1f}%: {preset['bands']} bands, {preset['rays']} rays, {preset['method']}"
                  f"{preset['budget'] or ''} -> error {error:.2f}%, {seconds:.2f} s (+{pilot_seconds:.2f} s pilot), "
                  f"{size} B/vertex")
        for rays in (256, 1024):
            settings = TransferSettings(bands=3, rays=rays)
            start = time.perf_counter()
            full = bake_transfer(points, normals, job.occluder, settings)
            full_seconds = time.perf_counter() - start
            start = time.perf_counter()
            adaptive, traced = bake_transfer_adaptive(points, normals, job.occluder, settings)
            adaptive_seconds = time.perf_counter() - start
            saving = 1 - traced / (len(points) * rays)
            e_full = shaded_percent(full, lights[3], reference_e)
            e_adaptive = shaded_percent(adaptive, lights[3], reference_e)
            rows.append({"scene": name, "adaptive_rays": rays, "rays_saved_fraction": saving,
                         "seconds_full": full_seconds, "seconds_adaptive": adaptive_seconds,
                         "error_full_percent": e_full, "error_adaptive_percent": e_adaptive})
            print(f"  adaptive stop at {rays} rays: {100 * saving:.1f}% fewer rays, {full_seconds:.2f} -> "
                  f"{adaptive_seconds:.2f} s, error {e_full:.2f}% -> {e_adaptive:.2f}%")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()

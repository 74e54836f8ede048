"""Scene lights: shprt's 9-coefficient irradiance against Cycles' as an area light grows.

Ko & Ko: area lights suit PRT (low frequency), small lights do not (9 coefficients cannot
hold a sharp light). Measured: Suzanne (subdivided once) resting on a plane, lit only by
one disk area light straight above her, far away (20 m, so the light is nearly distant:
its direction varies over Suzanne by about 3 degrees), whose angular radius grows from 2 to
80 degrees at constant radiance. World black.

shprt bakes Suzanne's transfer once (the ground occludes), and the light is projected from
the centre of her bounds (core/lights); E = T . L per vertex. Cycles bakes DIFFUSE DIRECT
(E / pi) of the same vertices twice, with two seeds; their mean is the reference, and half
the RMS of their difference is its own noise, taken out of the error in quadrature. The error
is the RMS of shprt's E / pi minus the reference over Suzanne's vertices, as a percentage of
the reference's mean.

Usage: .venv/bin/python benchmarks/light_size_error.py [--samples 64] [--rays 512]
       [--json OUT.json] [--plot OUT.png]
       python benchmarks/light_size_error.py --plot-only IN.json OUT.png   (matplotlib, no bpy)
The numbers in docs/NOTES-lights.md come from the defaults (about 30 s on 2 cores);
matplotlib is in requirements-bench.txt (``make trade`` installs it).
"""

import argparse
import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

HALF_ANGLES_DEG = [2, 5, 10, 20, 30, 45, 60, 80]
DISTANCE = 20.0
#: Radiance of the light (W / (m^2 sr)): its power is radiance x pi x area.
RADIANCE = 1.0


def transfer(obj, bands=3):
    from shprt_addon.blender.scene.attributes import transfer_attribute_names
    columns = []
    for name in transfer_attribute_names(bands):
        values = np.empty(len(obj.data.vertices) * 4, dtype=np.float32)
        obj.data.attributes[name].data.foreach_get("color", values)
        columns.append(values.reshape(-1, 4)[:, :3])
    return np.concatenate(columns, axis=1)[:, :bands * bands].astype(np.float64)


def plot(result, path):
    """Error against the light's angular radius, log scale, to a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    ax.plot([r["half_angle_deg"] for r in rows], [r["error_percent"] for r in rows], "o-",
            label=f"shprt (9 coefficients, {result['rays']} rays) vs Cycles")
    ax.plot([r["half_angle_deg"] for r in rows], [r["cycles_noise_percent"] for r in rows], "x:",
            color="grey", label=f"Cycles' own noise ({result['samples']} spp x 2, taken out)")
    ax.set_xlabel("area light's angular radius seen from Suzanne (degrees)")
    ax.set_ylabel("RMS error of E/pi (% of its mean)")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title("Suzanne on a plane under one disk light, 20 m above")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)


def main():
    if len(sys.argv) == 4 and sys.argv[1] == "--plot-only":
        with open(sys.argv[2]) as f:
            plot(json.load(f), sys.argv[3])
        return 0
    import bpy
    from bench_scenes import suzanne_on_plane
    from shprt_addon.blender.bake.bake_job import bake_objects
    from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles
    from shprt_addon.blender.scene.light_sources import group_bounds_centre, group_points, light_source
    from shprt_addon.core.bake.transfer import TransferSettings
    from shprt_addon.core.lights.sources import angle_from_distant, project_light_source
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=64, help="Cycles samples per vertex (each of two seeds)")
    parser.add_argument("--rays", type=int, default=512, help="shprt rays per vertex")
    parser.add_argument("--levels", type=int, default=1, help="Suzanne's subdivision levels")
    parser.add_argument("--json", metavar="OUT.json")
    parser.add_argument("--plot", metavar="OUT.png")
    args = parser.parse_args()

    suzanne, ground = suzanne_on_plane(args.levels)
    scene = bpy.context.scene
    scene.world = None
    occluders = bpy.data.collections.new("occluders")
    scene.collection.children.link(occluders)
    occluders.objects.link(ground)
    bake_objects([suzanne], bpy.context.evaluated_depsgraph_get(), TransferSettings(bands=3, rays=args.rays),
                 occluders)
    t = transfer(suzanne)
    centre = group_bounds_centre([suzanne])
    points = group_points([suzanne])
    configure_cycles(scene, args.samples, max_bounces=0)

    data = bpy.data.lights.new("Panel", 'AREA')
    data.shape = 'DISK'
    light = bpy.data.objects.new("Panel", data)
    scene.collection.objects.link(light)
    light.location = (centre[0], centre[1], centre[2] + DISTANCE)
    rows = []
    print(f"{'half-angle':>10} {'error %':>8} {'Cycles noise %':>14} {'mean E/pi':>10} {'mean ratio':>10} "
          f"{'from distant':>12}")
    for half in HALF_ANGLES_DEG:
        radius = DISTANCE * math.tan(math.radians(half))
        data.size = 2.0 * radius
        data.energy = RADIANCE * math.pi * math.pi * radius * radius     # radiance x pi x area
        bpy.context.view_layer.update()
        bakes = []
        for seed in (0, 1):
            scene.cycles.seed = seed
            (values,) = bake_vertex_colors(scene, [suzanne], 'DIFFUSE', f"cycles_{half}_{seed}",
                                           pass_filter={'DIRECT'}, keep=False)
            bakes.append(values[:, :3].astype(np.float64))
        reference = 0.5 * (bakes[0] + bakes[1])
        noise = np.sqrt(np.mean((bakes[0] - bakes[1]) ** 2)) / 2.0       # of the mean of two
        source = light_source(light)
        ours = t @ project_light_source(source, centre, 3) / math.pi
        rms = math.sqrt(max(np.mean((ours - reference) ** 2) - noise ** 2, 0.0))
        mean = float(np.mean(reference))
        row = {"half_angle_deg": half, "error_percent": 100 * rms / mean, "cycles_noise_percent": 100 * noise / mean,
               "mean_e_over_pi": mean, "mean_ratio": float(np.mean(ours)) / mean, "angle_from_distant_deg": angle_from_distant(source, centre, points)}
        rows.append(row)
        print(f"{half:>10} {row['error_percent']:>8.2f} {row['cycles_noise_percent']:>14.2f} {mean:>10.4g} "
              f"{row['mean_ratio']:>10.4f} {row['angle_from_distant_deg']:>12.2f}")
    result = {"distance": DISTANCE, "samples": args.samples, "rays": args.rays, "levels": args.levels,
              "vertices": len(suzanne.data.vertices), "rows": rows}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
    if args.plot:
        plot(result, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())

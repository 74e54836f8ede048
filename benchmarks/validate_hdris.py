"""Real HDRIs: shprt's band-limited irradiance against Cycles' DIFFUSE DIRECT vertex bake.

Scene: Suzanne subdivided twice (7,958 vertices), resting on a 6 x 6 plane
(bench_scenes.suzanne_on_plane): the plane occludes her lower half and she occludes
herself. For each world (three of Blender's bundled HDRIs, two probes from
benchmarks/data/envmaps, and as a control the SH world of
tests/blender/validation_scenes.py, which is exactly 9 coefficients) the image is
the world's Environment Texture with default mapping, strength 1 and Closest
interpolation (so that Cycles sees the piecewise-constant image project_world
integrates), and:

- shprt bakes Suzanne's transfer once at 5 bands (its first 9 coefficients are the
  3-band transfer: an SH rotation never mixes bands) with the plane as occluder,
  plus a second seed to measure its own noise;
- project_world gives L at 1 .. 5 bands, and E / pi = T L / pi per vertex;
- Cycles bakes E / pi twice (two seeds), DIFFUSE with pass_filter {'DIRECT'}, into a
  FLOAT_COLOR POINT attribute; the reference is their mean, and half the RMS of their
  difference is the reference's own noise.

RMS and bias are percentages of the reference's mean over all vertices and
channels. Nothing is asserted: at 3 bands the error is the SH truncation of the
light (about 20% RMS for forest), which falls with more bands.

It also checks the .hdr probes' orientation: Blender's pixels against the file's
own RGBE scanlines (decoded here), and Probulator's lat-long convention (the probes'
source) against Blender's.

Usage: .venv/bin/python benchmarks/validate_hdris.py [--samples 256] [--rays 1024] [--json OUT]
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import image_world, suzanne_on_plane  # noqa: E402
from shprt_addon.blender.scene.attributes import transfer_attribute_names  # noqa: E402
from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_world  # noqa: E402
from shprt_addon.core.env.equirect import equirect_directions  # noqa: E402
from shprt_addon.core.sh.basis import sh_basis  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402

ENVMAPS = os.path.join(REPO, "benchmarks", "data", "envmaps")
BUNDLED = ["forest", "city", "sunset"]
PROBES = ["grace", "pisa"]
BANDS = [1, 2, 3, 4, 5]

#: The control world: exactly 9 SH coefficients per channel, all positive
#: (tests/blender/validation_scenes.py's SH_WORLD), as a 128 x 64 image.
SH_WORLD = np.array([[1.00, 1.00, 1.00], [0.25, 0.10, 0.30], [0.35, 0.40, 0.20], [0.30, 0.20, 0.10],
                     [0.12, 0.05, 0.10], [0.08, 0.10, 0.05], [0.10, 0.15, 0.05], [0.15, 0.05, 0.10],
                     [0.09, 0.10, 0.12]])


# --------------------------------------------------------------------------- worlds

def world_sources():
    """[(label, image loader)] for every world of the table."""
    folder = bpy.utils.system_resource('DATAFILES', path="studiolights/world")
    sources = [("SH world (control)", lambda: sh_world_image())]
    sources += [(f"{name}.exr (Blender)", lambda p=os.path.join(folder, f"{name}.exr"): load(p)) for name in BUNDLED]
    for name in PROBES:
        path = os.path.join(ENVMAPS, f"{name}_256x128.hdr")
        if os.path.isfile(path):
            sources.append((f"{name}_256x128.hdr (probe)", lambda p=path: load(p)))
        else:
            print(f"skipping {path}: not found (benchmarks/data/README.md lists the probes)")
    return sources


def load(path):
    return bpy.data.images.load(path, check_existing=False)


def sh_world_image():
    directions = equirect_directions(128, 64).reshape(-1, 3)
    pixels = (sh_basis(directions, 3) @ SH_WORLD).reshape(64, 128, 3)
    image = bpy.data.images.new("sh_world", 128, 64, alpha=True, float_buffer=True)
    rgba = np.ones((64, 128, 4), np.float32)
    rgba[..., :3] = pixels
    image.pixels.foreach_set(rgba.ravel())
    image.pack()              # packed bytes are a linear float EXR that Cycles reads exactly
    return image


def set_world(scene, image):
    world = image_world(scene, image)
    # Importance map as fine as the image (the default AUTOMATIC map is rebuilt per bake too).
    world.cycles.sampling_method = 'MANUAL'
    world.cycles.sample_map_resolution = max(256, image.size[0])
    return world


def image_pixels(image):
    w, h = image.size
    buf = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, image.channels)


# --------------------------------------------------------------------------- orientation checks

def read_rgbe(path):
    """(h, w, 3) float32 of a Radiance .hdr, rows in FILE order (first scanline = top for '-Y H +X W')."""
    with open(path, "rb") as f:
        data = f.read()
    header_end = data.index(b"\n\n") + 2
    line_end = data.index(b"\n", header_end)
    resolution = data[header_end:line_end].split()
    if resolution[0] != b"-Y" or resolution[2] != b"+X":
        raise ValueError(f"{path}: orientation {resolution} is not '-Y H +X W'")
    height, width = int(resolution[1]), int(resolution[3])
    pos = line_end + 1
    out = np.empty((height, width, 4), np.uint8)
    for row in range(height):
        if data[pos] == 2 and data[pos + 1] == 2:            # new run-length encoding, one channel at a time
            pos += 4
            for channel in range(4):
                col = 0
                while col < width:
                    count = data[pos]
                    pos += 1
                    if count > 128:
                        out[row, col:col + count - 128, channel] = data[pos]
                        pos += 1
                        col += count - 128
                    else:
                        out[row, col:col + count, channel] = np.frombuffer(data, np.uint8, count, pos)
                        pos += count
                        col += count
        else:                                                 # flat RGBE
            out[row] = np.frombuffer(data, np.uint8, width * 4, pos).reshape(width, 4)
            pos += width * 4
    exponent = out[..., 3].astype(np.int32)
    scale = np.where(exponent > 0, np.ldexp(1.0, exponent - 136), 0.0)
    return (out[..., :3] * scale[..., None]).astype(np.float32)


def check_probe_rows(path):
    """Max |Blender pixel - file texel| with Blender's row 0 taken as the file's LAST scanline."""
    image = load(path)
    blender = image_pixels(image)[..., :3]
    own = read_rgbe(path)[::-1]
    bpy.data.images.remove(image)
    return float(np.abs(blender - own).max()), float(np.abs(blender - own[::-1]).max())


def probulator_directions(width, height):
    """Probulator's latLongTexcoordToCartesian (Y up, v from the top) at texel centres, turned Z up.

    theta = pi (2u - 1), phi = pi v: (sin phi sin theta, cos phi, -sin phi cos theta); Y up to Z up
    is Blender (x, y, z) = (x, -z, y), the proper rotation glTF's frame uses.
    """
    u = (np.arange(width) + 0.5) / width
    v_top = (np.arange(height) + 0.5) / height
    theta = math.pi * (2 * u[None, :] - 1)
    phi = math.pi * v_top[:, None]
    x, y, z = np.sin(phi) * np.sin(theta), np.cos(phi) * np.ones_like(theta), -np.sin(phi) * np.cos(theta)
    return np.stack([x, -z, y], axis=-1)[::-1]                # rows bottom-up, as Blender stores them


def convention_rotation(width=256, height=128):
    """The best orthogonal R with Blender's d = R (Probulator's d) for every texel, its det and residual."""
    a = probulator_directions(width, height).reshape(-1, 3)
    b = equirect_directions(width, height).reshape(-1, 3)
    u, _, vt = np.linalg.svd(b.T @ a)
    r = u @ vt
    return r, float(np.linalg.det(r)), float(np.abs(a @ r.T - b).max())


# --------------------------------------------------------------------------- bakes

def shprt_transfer(obj, occluders, rays, seed):
    settings = TransferSettings(bands=max(BANDS), rays=rays, seed=seed)
    start = time.perf_counter()
    bake_objects([obj], bpy.context.evaluated_depsgraph_get(), settings, occluders)
    seconds = time.perf_counter() - start
    columns = []
    for name in transfer_attribute_names(max(BANDS)):
        buf = np.empty(len(obj.data.vertices) * 4, np.float32)
        obj.data.attributes[name].data.foreach_get("color", buf)
        columns.append(buf.reshape(-1, 4)[:, :3])
    return np.concatenate(columns, axis=1)[:, :max(BANDS) ** 2].astype(np.float64), seconds


def cycles_direct(scene, obj, samples, seed):
    configure_cycles(scene, samples, seed=seed, max_bounces=0)     # the DIRECT pass needs no bounces
    start = time.perf_counter()
    (values,) = bake_vertex_colors(scene, [obj], 'DIFFUSE', f"cycles_{seed}", {'DIRECT'}, keep=False)
    seconds = time.perf_counter() - start
    return values[:, :3].astype(np.float64), seconds


def figures(ours, reference):
    d = ours - reference
    mean = float(reference.mean())
    return 100 * float(np.sqrt(np.mean(d ** 2))) / mean, 100 * float(d.mean()) / mean


def spread(ours, reference):
    """The 95th percentile and the largest |d| (as % of the mean), and the median of |d| / E per vertex
    (over vertices brighter than a tenth of the mean, whose relative error means something)."""
    d = np.abs(ours - reference).mean(axis=1)
    level = reference.mean(axis=1)
    mean = float(reference.mean())
    lit = level > 0.1 * mean
    return (100 * float(np.percentile(d, 95)) / mean, 100 * float(d.max()) / mean,
            100 * float(np.median(d[lit] / level[lit])))


# --------------------------------------------------------------------------- main

def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=256, help="Cycles samples per bake (two seeds)")
    parser.add_argument("--rays", type=int, default=1024, help="shprt rays per vertex")
    parser.add_argument("--json")
    args = parser.parse_args()

    print("Orientation of the probes (benchmarks/data/envmaps):")
    r, det, residual = convention_rotation()
    print(f"  Blender's direction of a texel = R . Probulator's (its source's lat-long convention, turned Z up): "
          f"det R = {det:+.0f} (no mirror), residual {residual:.1e}, R = {np.round(r, 6).tolist() }")
    for name in PROBES:
        path = os.path.join(ENVMAPS, f"{name}_256x128.hdr")
        if os.path.isfile(path):
            bottom_first, top_first = check_probe_rows(path)
            print(f"  {name}: Blender's row 0 = the file's last scanline (max diff {bottom_first:.2e}; "
                  f"the other way round {top_first:.3g}): the file's top row is +Z")

    suzanne, ground = suzanne_on_plane(2)
    scene = bpy.context.scene
    occluders = bpy.data.collections.new("Occluders")
    occluders.objects.link(ground)
    transfer, shprt_seconds = shprt_transfer(suzanne, occluders, args.rays, seed=0)
    other_seed, _ = shprt_transfer(suzanne, occluders, args.rays, seed=1)
    print(f"\nSuzanne: {len(suzanne.data.vertices):,} vertices; shprt {max(BANDS)} bands x {args.rays} rays "
          f"in {shprt_seconds:.1f} s; Cycles DIFFUSE DIRECT {args.samples} spp x 2 seeds")

    rows = []
    for label, make_image in world_sources():
        image = make_image()
        set_world(scene, image)
        lights = {b: project_world(scene, b).coefficients for b in BANDS}
        first, seconds = cycles_direct(scene, suzanne, args.samples, seed=0)
        second, _ = cycles_direct(scene, suzanne, args.samples, seed=1)
        reference = 0.5 * (first + second)
        mean = float(reference.mean())
        cycles_noise = 100 * 0.5 * float(np.sqrt(np.mean((first - second) ** 2))) / mean
        e3 = transfer[:, :9] @ lights[3] / math.pi
        e3_other = other_seed[:, :9] @ lights[3] / math.pi
        shprt_noise = 100 * float(np.sqrt(np.mean((e3 - e3_other) ** 2))) / math.sqrt(2) / mean
        row = {"world": label, "size": list(image.size), "max_radiance": float(image_pixels(image)[..., :3].max()),
               "mean_e_over_pi": mean, "cycles_seconds": seconds, "cycles_noise_percent": cycles_noise,
               "shprt_noise_percent": shprt_noise, "bands": {}}
        for b in BANDS:
            rms, bias = figures(transfer[:, :b * b] @ lights[b] / math.pi, reference)
            row["bands"][b] = {"rms_percent": rms, "bias_percent": bias}
        row["p95_percent"], row["max_percent"], row["median_relative_percent"] = spread(e3, reference)
        rows.append(row)
        print(f"  {label}: Cycles {seconds:.1f} s per bake; " + ", ".join(
            f"{b} bands RMS {row['bands'][b]['rms_percent']:.2f}% bias {row['bands'][b]['bias_percent']:+.2f}%"
            for b in BANDS))

    print("\n| world | texels | max radiance | mean E/pi | Cycles noise | shprt noise | RMS % at 1 / 2 / 3 / 4 / 5 bands "
          "| bias % at 3 / 5 bands | 3 bands: p95 / max abs % | 3 bands: median relative % |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        rms = " / ".join(f"{row['bands'][b]['rms_percent']:.1f}" for b in BANDS)
        print(f"| {row['world']} | {row['size'][0]}x{row['size'][1]} | {row['max_radiance']:.4g} "
              f"| {row['mean_e_over_pi']:.4g} | {row['cycles_noise_percent']:.2f}% | {row['shprt_noise_percent']:.2f}% "
              f"| {rms} | {row['bands'][3]['bias_percent']:+.2f} / {row['bands'][5]['bias_percent']:+.2f} "
              f"| {row['p95_percent']:.1f} / {row['max_percent']:.1f} | {row['median_relative_percent']:.1f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"vertices": len(suzanne.data.vertices), "samples": args.samples, "rays": args.rays,
                       "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()

"""Compression figures: every method on the sample scene, the Stanford bunny and the armadillo.

For each mesh (the sample scene's five, baked as one group under its world; the bunny
and the armadillo each alone under Blender's bundled forest.exr), baked at 256 rays
through the add-on's bake (bake_runner.bake_objects, float method) and read back from
its SHPRT_T* attributes (float32, as a saved file holds them), this script designs
every codec of shprt_addon/core/codec/compression.py and measures it with the definitions
of core/codec/metrics.py:

1. a table of M1-M4 (mid-rise and mid-tread) and auto32/48/64: bytes per vertex,
   coefficient PSNR, max abs error, shaded RMS % and max %, shaded PSNR, design time;
2. the energy by coefficient (Ko & Ko's "Square Norms by Band");
3. the mid-tread gain at 4 bits: pooled PSNR of fields 5-8 of M2, mid-tread minus
   mid-rise (Ko & Ko: about +1 dB), and M3 minus M2 there (Ko & Ko: 1.3-1.5 dB);
4. for M1, the measures that could be Ko & Ko's "PSNR > 78 dB" (see NOTES-compression.md);
5. with --render, the sample scene rendered by Cycles (emission = E / pi, with the
   world behind) from float and from M1-decoded transfer, and the PSNR of the two
   images with the peak taken over the rendered image.

Usage: .venv/bin/python benchmarks/compression_figures.py [--rays 256] [--json out/compression_figures.json]
       [--table docs/compression_table.md] [--render] [--meshes sample,bunny,armadillo]
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)
sys.path.insert(0, HERE)

import bpy  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.world_reader import project_hdri_file, project_world  # noqa: E402
from shprt_addon.core.codec.compression import design_codec  # noqa: E402
from shprt_addon.core.colour import luminance  # noqa: E402
from shprt_addon.core.codec.metrics import (coefficient_errors, energy_by_coefficient,  # noqa: E402
                                                  shaded_errors)
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from mesh_files import read_off, y_up_to_z_up  # noqa: E402

SAMPLE_SCENE = os.path.join(REPO, "sample_scenes", "shprt_sample.blend")
BENCH_MESHES = os.path.join(REPO, "benchmarks", "data", "meshes")
BUNNY = os.path.join(BENCH_MESHES, "stanford-bunny_ajacobson.obj")
ARMADILLO = os.path.join(BENCH_MESHES, "armadillo_52k_cgal.off")

#: (row label, method, quantizer kind, budget) in table order.
CODECS = ([(f"{m} {k}", m, k, 48) for m in ("M1", "M2", "M3", "M4") for k in ("midrise", "midtread")]
          + [(f"auto{b}", "auto", "midrise", b) for b in (32, 48, 64)])

#: Ko & Ko's energy shares of coefficients 0-3 ("Square Norms by Band"), percent.
SEED_ENERGY = [34.8, 17.1, 15.3, 17.1]

#: M2's four 4-bit fields (coefficients 5-8), where Ko & Ko measured mid-tread's gain.
FOUR_BIT_FIELDS = [5, 6, 7, 8]


# --------------------------------------------------------------------------- meshes

def _smooth(obj):
    for polygon in obj.data.polygons:
        polygon.use_smooth = True
    return obj


def forest_light():
    folder = bpy.utils.system_resource('DATAFILES', path='studiolights/world')
    return project_hdri_file(os.path.join(folder, "forest.exr"), 3).coefficients


def load_sample_scene():
    bpy.ops.wm.open_mainfile(filepath=SAMPLE_SCENE, load_ui=False)
    scene = bpy.context.scene
    objects = [o for o in scene.objects if o.type == 'MESH' and o.visible_get()]
    return objects, project_world(scene, 3).coefficients


def load_bunny():
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.obj_import(filepath=BUNNY)
    return [_smooth(bpy.context.selected_objects[0])], forest_light()


def load_armadillo():
    bpy.ops.wm.read_homefile(use_empty=True)
    vertices, faces = read_off(ARMADILLO)
    vertices = y_up_to_z_up(vertices)                       # the file is Y up; Blender is Z up
    mesh = bpy.data.meshes.new("armadillo")
    mesh.from_pydata(vertices.tolist(), [], faces)
    mesh.update()
    obj = bpy.data.objects.new("armadillo", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return [_smooth(obj)], forest_light()


MESH_SETS = {"sample": load_sample_scene, "bunny": load_bunny, "armadillo": load_armadillo}


def stored_transfer(mesh):
    """(elements, 9) float64 transfer from SHPRT_T0..T2 (float32 RGB: coefficient 3j + c is T{j}[c])."""
    columns = []
    for j in range(3):
        attribute = mesh.attributes[f"SHPRT_T{j}"]
        rgba = np.empty(len(attribute.data) * 4, dtype=np.float32)
        attribute.data.foreach_get("color", rgba)
        columns.append(rgba.reshape(-1, 4)[:, :3])
    return np.concatenate(columns, axis=1).astype(np.float64)


def bake(objects, rays):
    """Bake ``objects`` as one group (float) and return {object name: (elements, 9) transfer}, seconds."""
    result = bake_objects(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=rays))
    return {o.name: stored_transfer(o.data) for o in objects}, result.seconds


# --------------------------------------------------------------------------- measures

def pooled_psnr(original, decoded, fields):
    """The coefficient PSNR restricted to ``fields``: 10 log10(1 / mean_k(MSE_k / range_k^2)) over them."""
    return coefficient_errors(original[:, fields], decoded[:, fields])["coefficient_psnr"]


def _display_psnr(a, b):
    """PSNR, peak 255, of two 8-bit images (inf when equal)."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255.0 ** 2 / mse)


def srgb_encode(linear):
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def candidate_78_measures(original, decoded, light):
    """Measures of an M1 result that could be Ko & Ko's 78 dB (all in dB; see NOTES-compression.md)."""
    weights = luminance(np.asarray(light)[:9])
    e, e_hat = original @ weights, decoded @ weights
    peak_e = float(np.abs(e).max())
    mse_all = float(np.mean((decoded - original) ** 2))
    shaded_mse = float(np.mean((e_hat - e) ** 2))
    shown = np.clip(e / peak_e, 0, 1), np.clip(e_hat / peak_e, 0, 1)
    return {
        # the definition of record: per-coefficient range as the peak, pooled
        "coefficient_psnr": coefficient_errors(original, decoded)["coefficient_psnr"],
        # one peak for all: the largest |T_k| anywhere, MSE over every coefficient
        "global_peak_psnr": 10 * math.log10(float(np.abs(original).max()) ** 2 / mse_all),
        # signal power instead of peak: sum of T^2 over sum of error^2 (an SNR)
        "snr_of_sums": 10 * math.log10(float(np.sum(original ** 2)) / float(np.sum((decoded - original) ** 2))),
        # shaded E, peak the brightest vertex (the report's shaded_psnr)
        "shaded_psnr": 10 * math.log10(peak_e ** 2 / shaded_mse),
        # the shaded vertex colours shown as 8-bit (E / max E), linear and sRGB-encoded, peak 255
        "display_8bit_linear_psnr": _display_psnr(np.round(255 * shown[0]), np.round(255 * shown[1])),
        "display_8bit_srgb_psnr": _display_psnr(np.round(255 * srgb_encode(shown[0])),
                                                np.round(255 * srgb_encode(shown[1]))),
        # the 4 pi Ko & Ko removed, left in the peak but not in the error: +20 log10(4 pi) = +21.98 dB
        "coefficient_psnr_with_4pi_peak": coefficient_errors(original, decoded)["coefficient_psnr"]
        + 20 * math.log10(4 * math.pi),
    }


def measure_mesh(transfer, light):
    """Every codec's figures on one mesh, its energy shares, the 4-bit gains and the 78 dB candidates."""
    rows, decoded_by = [], {}
    for label, method, kind, budget in CODECS:
        start = time.perf_counter()
        codec = design_codec(transfer, method, kind, budget)
        design_seconds = time.perf_counter() - start
        decoded = codec.decode(codec.encode(transfer))
        decoded_by[label] = decoded
        errors = coefficient_errors(transfer, decoded)
        errors.update(shaded_errors(transfer, decoded, light))
        rows.append({"codec": label, "bits": codec.bits, "quantizers": [q.kind for q in codec.quantizers],
                     "bytes_per_vertex": codec.bytes_per_vertex, "design_seconds": design_seconds, **errors})
    four = {label: pooled_psnr(transfer, decoded_by[label], FOUR_BIT_FIELDS)
            for label in ("M2 midrise", "M2 midtread", "M3 midrise")}
    return {
        "elements": int(transfer.shape[0]),
        "rows": rows,
        "energy_by_coefficient": energy_by_coefficient(transfer),
        "four_bit_fields_psnr": four,
        "midtread_gain_4bit_db": four["M2 midtread"] - four["M2 midrise"],
        "m3_gain_4bit_db": four["M3 midrise"] - four["M2 midrise"],
        "m1_candidates": candidate_78_measures(transfer, decoded_by["M1 midrise"], light),
    }


# --------------------------------------------------------------------------- output

def _f(value, digits=2):
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "exact"
    return f"{value:.{digits}f}"


def markdown(results, rays):
    lines = [f"# Compression figures ({rays} rays per vertex)", "",
             "Generated by `.venv/bin/python benchmarks/compression_figures.py`; definitions in",
             "`shprt_addon/core/codec/metrics.py` and docs/NOTES-compression.md.", ""]
    for mesh, entry in results["meshes"].items():
        lines += [f"## {mesh} ({entry['elements']:,} elements, light: {entry['light_source']})", "",
                  "| codec | bits | bytes/vertex | coefficient PSNR dB | max abs error | shaded RMS % | "
                  "shaded max % | shaded PSNR dB | design s |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for row in entry["rows"]:
            lines.append(f"| {row['codec']} | {','.join(map(str, row['bits']))} | {row['bytes_per_vertex']} | "
                         f"{_f(row['coefficient_psnr'])} | {row['max_abs_error']:.2e} | "
                         f"{_f(row['shaded_rms_percent'], 3)} | {_f(row['shaded_max_percent'], 3)} | "
                         f"{_f(row['shaded_psnr'])} | {row['design_seconds']:.3f} |")
        lines.append("")
    lines += ["## Energy by coefficient (share of sum of T_k^2, %)", "",
              "| mesh | " + " | ".join(str(k) for k in range(9)) + " | first 4 |",
              "|---|" + "---|" * 10,
              "| Ko & Ko | " + " | ".join(f"{v:.1f}" for v in SEED_ENERGY) + " | - | - | - | - | - | 84.3 (\"85%\") |"]
    for mesh, entry in results["meshes"].items():
        shares = [100 * s for s in entry["energy_by_coefficient"]]
        lines.append(f"| {mesh} | " + " | ".join(f"{s:.1f}" for s in shares) + f" | {sum(shares[:4]):.1f} |")
    lines += ["", "## Fields 5-8 (M2's four 4-bit fields): pooled PSNR, dB", "",
              "| mesh | M2 mid-rise | M2 mid-tread | mid-tread gain | M3 (Lloyd-Max) | M3 gain |",
              "|---|---|---|---|---|---|"]
    for mesh, entry in results["meshes"].items():
        four = entry["four_bit_fields_psnr"]
        lines.append(f"| {mesh} | {four['M2 midrise']:.2f} | {four['M2 midtread']:.2f} | "
                     f"{entry['midtread_gain_4bit_db']:+.2f} | {four['M3 midrise']:.2f} | "
                     f"{entry['m3_gain_4bit_db']:+.2f} |")
    lines += ["", "Evenly spread values would give mid-tread 20 log10(16/15) = +0.56 dB at 4 bits.", "",
              "## M1 (mid-rise): measures that could be Ko & Ko's \"PSNR > 78 dB\"", "",
              "| mesh | " + " | ".join(CANDIDATE_LABELS.values()) + " |",
              "|---|" + "---|" * len(CANDIDATE_LABELS)]
    for mesh, entry in results["meshes"].items():
        c = entry["m1_candidates"]
        lines.append(f"| {mesh} | " + " | ".join(_f(c[k]) for k in CANDIDATE_LABELS) + " |")
    if results.get("render"):
        r = results["render"]
        lines += ["", f"## Rendered sample scene ({r['width']}x{r['height']}, Cycles, emission E / pi, world "
                  "visible): M1 mid-rise against float", "",
                  f"Objects cover {100 * r['object_coverage']:.1f}% of the image; the image's maximum is "
                  f"{r['image_max']:.3g} (the world), the objects' {r['object_max']:.3g}.", "",
                  "| PSNR of the two images | dB |", "|---|---|"]
        lines += [f"| {key} | {_f(value)} |" for key, value in r["psnr"].items()]
    return "\n".join(lines) + "\n"


CANDIDATE_LABELS = {
    "coefficient_psnr": "coefficient PSNR (range peak)",
    "global_peak_psnr": "one peak max abs T",
    "snr_of_sums": "SNR of sums",
    "shaded_psnr": "shaded PSNR (max E)",
    "display_8bit_linear_psnr": "8-bit display, linear",
    "display_8bit_srgb_psnr": "8-bit display, sRGB",
    "coefficient_psnr_with_4pi_peak": "range peak x 4 pi",
}


def _json_ready(value):
    """inf and nan are not JSON: an exact figure is written as null."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--json", default=os.path.join(REPO, "out", "compression_figures.json"))
    parser.add_argument("--table", default=os.path.join(REPO, "docs", "compression_table.md"))
    parser.add_argument("--render", action="store_true", help="also render the sample scene (Cycles, slow)")
    parser.add_argument("--meshes", default=",".join(MESH_SETS), help=f"comma-separated, of {', '.join(MESH_SETS)}")
    args = parser.parse_args()
    results = {"rays": args.rays, "meshes": {}}
    for set_name in [m.strip() for m in args.meshes.split(",")]:
        load = MESH_SETS[set_name]
        objects, light = load()
        transfers, seconds = bake(objects, args.rays)
        print(f"{set_name}: baked {len(objects)} object(s) in {seconds:.1f} s")
        for name, transfer in transfers.items():
            label = f"sample scene: {name}" if set_name == "sample" else set_name
            entry = measure_mesh(transfer, light)
            entry["light_source"] = "its world (courtyard.exr)" if set_name == "sample" else "forest.exr"
            results["meshes"][label] = entry
            best = {row["codec"]: row["coefficient_psnr"] for row in entry["rows"]}
            print(f"  {label}: {entry['elements']} elements; M1 {best['M1 midrise']:.2f} dB, "
                  f"M2 {best['M2 midrise']:.2f}, auto48 {best['auto48']:.2f}")
        if set_name == "sample" and args.render:
            from render_compare import render_m1_against_float
            results["render"] = render_m1_against_float(objects, transfers, light)
            print(f"  render: {results['render']['psnr']}")
    os.makedirs(os.path.dirname(args.json), exist_ok=True)
    with open(args.json, "w") as f:
        json.dump(_json_ready(results), f, indent=1)
    with open(args.table, "w") as f:
        f.write(markdown(results, args.rays))
    print(f"wrote {args.json} and {args.table}")


if __name__ == "__main__":
    main()

"""Texel bakes against vertex bakes: texels per second, vertices per second at the same rays, and peak memory.

The Stanford bunny (benchmarks/data) unwrapped by Smart UV Project, alone (its own
shadows), baked per vertex and then into a W x W map through the whole Blender path
(read, trace, dilate, write the images). One resolution per run, so that the peak
RSS is that resolution's: run it once per size.

Usage: .venv/bin/python benchmarks/bench_texels.py --resolution 1024 [--rays 64] [--method M2] [--json OUT]

--method (default float): a packed method adds the code maps, their codec design (on at
most core/texels/texel_codes.DESIGN_TEXELS texels) and the block-wise encode to the bake.
--compare-design (after the figures, so not in the peak): the codes of a design on every
covered texel (the vertex bake's way) against the bake's, read back from the maps: the share
of texels whose codes differ and both designs' coefficient PSNR (this bake has no margin,
--dilate 0, so that the maps' filled texels are the covered ones).
"""

import argparse
import json
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import bpy  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.bake.texel_bake import TexelBakeJob  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.core.codec.compression import METHODS, CompressionSettings  # noqa: E402
from shprt_addon.core.texels.texel_settings import TexelSettings  # noqa: E402

BUNNY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "meshes", "stanford-bunny_ajacobson.obj")


def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def unwrapped_bunny():
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.obj_import(filepath=BUNNY)
    bunny = bpy.context.selected_objects[0]
    bpy.context.view_layer.objects.active = bunny
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.uv.smart_project(island_margin=0.01)
    bpy.ops.object.mode_set(mode='OBJECT')
    bunny.data.shade_smooth()
    return bunny


def compare_designs(obj, method):
    """Codes of a design on every covered texel against the bake's (read from its images)."""
    import numpy as np
    from shprt_addon.core.codec.compression import codec_from_metadata
    from shprt_addon.core.codec.metrics import coefficient_errors
    from shprt_addon.core.texels.maps import codes_from_packed_maps
    metadata = obj.data["shprt_texels"]
    names = list(metadata["maps"])

    def pixels(name):
        image = bpy.data.images[name]
        out = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(out)
        return out.reshape(-1, 4)
    floats = [pixels(n) for n in names if "_SHPRT_T" in n]
    covered = np.flatnonzero(floats[0][:, 3] > 0)
    transfer = np.concatenate([f[covered, :3] for f in floats], axis=1)[:, :9].astype(np.float64)
    del floats
    codec = codec_from_metadata(metadata["codec"].to_dict())
    ours = codes_from_packed_maps([np.rint(pixels(n)[covered] * 255).astype(np.uint8) for n in names
                                   if "_SHPRT_Q" in n], codec.bytes_per_vertex)
    whole = CompressionSettings(method).design(transfer)
    theirs = whole.encode(transfer)
    differ = float(np.mean(np.any(ours != theirs, axis=1)))
    psnr_ours = coefficient_errors(transfer, codec.decode(ours))["coefficient_psnr"]
    psnr_whole = coefficient_errors(transfer, whole.decode(theirs))["coefficient_psnr"]
    print(f"design on every texel vs the bake's: codes differ at {100 * differ:.3f} % of {covered.size:,} filled "
          f"texels; coefficient PSNR {psnr_ours:.2f} dB (bake) vs {psnr_whole:.2f} dB (every texel)")
    return {"codes_differ_share": differ, "psnr_bake": psnr_ours, "psnr_every_texel": psnr_whole}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=1024)
    parser.add_argument("--rays", type=int, default=64)
    parser.add_argument("--texel-samples", type=int, default=4)
    parser.add_argument("--method", default="float", choices=METHODS)
    parser.add_argument("--compare-design", action="store_true")
    parser.add_argument("--json")
    args = parser.parse_args()
    bunny = unwrapped_bunny()
    settings = TransferSettings(rays=args.rays)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    start = time.perf_counter()
    vertex = bake_objects([bunny], depsgraph, settings)
    vertex_seconds = time.perf_counter() - start
    before = rss_mb()
    start = time.perf_counter()
    # The job's two halves, so that the peak of tracing, dilating and encoding (run) is told apart
    # from the peak of making the images (finish).
    job = TexelBakeJob([bunny], depsgraph, settings, TexelSettings(args.resolution, args.resolution,
                                                                   samples=args.texel_samples,
                                                                   dilate=0 if args.compare_design else None),
                       compression=CompressionSettings(args.method))
    job.run()
    after_run = rss_mb()
    texel = job.finish()
    texel_seconds = time.perf_counter() - start
    report = texel.objects[0].as_report()
    row = {"resolution": args.resolution, "rays": args.rays, "method": args.method, "texel_samples": args.texel_samples,
           "vertices": vertex.objects[0].points, "vertex_seconds": vertex_seconds,
           "vertices_per_second": vertex.objects[0].points / vertex_seconds,
           "covered_texels": report["covered_texels"], "samples_traced": report["sample_points"],
           "texel_seconds": texel_seconds, "texels_per_second": report["covered_texels"] / texel_seconds,
           "samples_per_second": report["sample_points"] / texel_seconds,
           "peak_rss_mb": rss_mb(), "rss_before_texels_mb": before, "peak_rss_after_run_mb": after_run}
    print(f"{args.resolution}^2, {args.rays} rays, {args.method}: {row['vertices']:,} vertices in {vertex_seconds:.1f} s "
          f"({row['vertices_per_second']:,.0f}/s); {row['covered_texels']:,} texels ({row['samples_traced']:,} "
          f"samples) in {texel_seconds:.1f} s ({row['texels_per_second']:,.0f} texels/s, "
          f"{row['samples_per_second']:,.0f} samples/s); peak RSS {row['peak_rss_mb']:.0f} MB "
          f"({after_run:.0f} MB by the end of tracing and encoding) "
          f"(before the texel bake {before:.0f} MB)")
    if args.compare_design and args.method != "float":
        row.update(compare_designs(bunny, args.method))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(row, f, indent=2)


if __name__ == "__main__":
    main()

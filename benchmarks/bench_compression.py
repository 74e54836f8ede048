"""Encode + decode speed of every codec on 1M vertices of realistic transfer.

The transfer: the armadillo (benchmarks/data/meshes/armadillo_52k_cgal.off, 26,002
vertices) baked by the core with Embree (64 rays; no bpy), tiled to 1,000,000 rows and
each copy perturbed by Gaussian noise of 1% of each coefficient's standard deviation,
so every value is distinct (no Lloyd-Max "exact" shortcut) while the distributions stay
those of a real mesh. For each codec (M1-M4 with both uniform kinds, auto32/48/64):
the codec's design time once (Lloyd-Max and auto design on a DESIGN_SAMPLE subset),
then the median of --repeats runs of encode (quantize + pack) + decode (unpack + level
lookup) of all 1M rows, in wall and in CPU time (the machine is shared), with the
split between the two. Goal: <= 0.5 s per codec.

Usage: .venv/bin/python benchmarks/bench_compression.py [--vertices 1000000] [--repeats 5] [--json OUT]
"""

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, REPO)
sys.path.insert(0, HERE)

from mesh_files import read_off, triangulate, vertex_normals, y_up_to_z_up  # noqa: E402
from shprt_addon.core.codec.compression import design_codec  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer  # noqa: E402
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder  # noqa: E402
from shprt_addon.raytrace.triangle_scene import TriangleScene  # noqa: E402

ARMADILLO = os.path.join(REPO, "benchmarks", "data", "meshes", "armadillo_52k_cgal.off")
CODECS = ([(f"{m} {k}", m, k, 48) for m in ("M1", "M2", "M3", "M4") for k in ("midrise", "midtread")]
          + [(f"auto{b}", "auto", "midrise", b) for b in (32, 48, 64)])
#: Noise added to each tiled copy, as a fraction of each coefficient's standard deviation.
NOISE_FRACTION = 0.01
GOAL_SECONDS = 0.5


def synthetic_transfer(vertices, rays=64, seed=0):
    v, faces = read_off(ARMADILLO)
    v = y_up_to_z_up(v)
    triangles = triangulate(faces)
    normals = vertex_normals(v, triangles)
    start = time.perf_counter()
    base = bake_transfer(v, normals, EmbreeOccluder(TriangleScene(v, triangles)), TransferSettings(rays=rays))
    print(f"baked the armadillo ({len(v):,} vertices, {rays} rays) in {time.perf_counter() - start:.1f} s")
    copies = -(-vertices // len(base))
    tiled = np.tile(base, (copies, 1))[:vertices]
    rng = np.random.default_rng(seed)
    return tiled + rng.normal(0.0, 1.0, tiled.shape) * (NOISE_FRACTION * base.std(axis=0))


def time_codec(transfer, method, kind, budget, repeats):
    """Design once, then ``repeats`` encode + decode runs: medians of wall and of CPU (process) time.

    The machine is shared: wall time includes waiting for a core, CPU time does not
    (numpy runs these single-threaded), so both are kept.
    """
    start = time.perf_counter()
    codec = design_codec(transfer, method, kind, budget)
    design = time.perf_counter() - start
    walls, cpus, encodes, decodes = [], [], [], []
    for _ in range(repeats):
        cpu, start = time.process_time(), time.perf_counter()
        packed = codec.encode(transfer)
        middle = time.perf_counter()
        codec.decode(packed)
        end = time.perf_counter()
        cpus.append(time.process_time() - cpu)
        walls.append(end - start)
        encodes.append(middle - start)
        decodes.append(end - middle)
    return {"design_seconds": design, "encode_seconds": statistics.median(encodes),
            "decode_seconds": statistics.median(decodes), "encode_decode_seconds": statistics.median(walls),
            "encode_decode_cpu_seconds": statistics.median(cpus), "bytes_per_vertex": codec.bytes_per_vertex}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json")
    args = parser.parse_args()
    transfer = synthetic_transfer(args.vertices)
    print(f"{args.vertices:,} vertices x 9 coefficients; median of {args.repeats} runs")
    print(f"load average at the start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"{'codec':<12} {'bytes':>5} {'enc+dec wall s':>15} {'enc+dec CPU s':>14} {'encode s':>9} "
          f"{'decode s':>9} {'design s':>9}")
    rows = []
    for label, method, kind, budget in CODECS:
        row = {"codec": label, **time_codec(transfer, method, kind, budget, args.repeats)}
        rows.append(row)
        flag = "" if row["encode_decode_cpu_seconds"] <= GOAL_SECONDS else "  over the goal"
        print(f"{label:<12} {row['bytes_per_vertex']:>5} {row['encode_decode_seconds']:>15.3f} "
              f"{row['encode_decode_cpu_seconds']:>14.3f} {row['encode_seconds']:>9.3f} "
              f"{row['decode_seconds']:>9.3f} {row['design_seconds']:>9.3f}{flag}")
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"vertices": args.vertices, "repeats": args.repeats, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()

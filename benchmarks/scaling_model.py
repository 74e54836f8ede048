"""A model of a distributed bake's wall time on 1, 4, 16 and 64 machines, from measured parts.

Reads the JSON of benchmarks/bench_cluster.py (the 1M-triangle scene on this machine) and
scales its parts to a scene of --triangles at --rays rays per point with --bounces bounces:

  wall(N) = head + bvh + send(N) + rays / (N * cores * rate) + tasks * per_task + tail

  head    : reading the .blend, building the job, merging and writing: measured, times the
            size ratio (each is linear in points or triangles).
  bvh     : one worker's BVH build, measured, times size ratio * log(t) / log(t_measured): every
            machine builds its own at once, so it is on the path once.
  send(N) : the job to every machine: Dask's scatter(broadcast=True) sends from the client,
            N * job bytes / bandwidth (a tree-shaped copy would cost log2(N + 1) times one).
  rays    : points * rays * (1 + bounces), on the assumption that each bounce gathers over
            as many rays as the direct pass at the same cost per ray (interreflections are
            not built yet; Ko & Ko's and Sloan's bounce passes reuse the direct pass's
            rays, so this is an upper bound on tracing).
  rate    : rays per second per core, the measured one-thread rate divided by the BVH depth
            ratio log(t) / log(t_measured).
  per_task: Dask's measured round trip per task; tail: one task of RAYS_PER_TASK rays.

Usage: .venv/bin/python benchmarks/scaling_model.py out/bench_cluster.json [--rate RAYS_PER_S]
"""

import argparse
import json
import math


def model(measured, triangles, rays_per_point, bounces, cores, bandwidth, rate, machines, rays_per_task):
    scale = triangles / measured["triangles"]
    depth = math.log(triangles) / math.log(measured["triangles"])
    points = measured["points"] * scale
    head = scale * (measured["cluster_read"] + measured["cluster_job_arrays"] + measured["cluster_hash"]
                    + measured["cluster_merge_and_compress"] + measured["cluster_write"])
    bvh = measured["bvh_build"] * scale * depth
    job_bytes = measured["job_bytes"] * scale
    rays = points * rays_per_point * (1 + bounces)
    per_core = rate / depth
    tasks = math.ceil(rays / rays_per_task)
    per_task = measured["trivial_tasks_round_trip"] / measured["cluster_tasks"]
    rows = []
    for n in machines:
        send = n * job_bytes / bandwidth
        tree = math.ceil(math.log2(n + 1)) * job_bytes / bandwidth
        trace = rays / (n * cores * per_core)
        tail = rays_per_task / per_core
        fixed = head + bvh + tasks * per_task + tail
        rows.append({"machines": n, "head": head, "bvh": bvh, "send": send, "trace": trace,
                     "scheduling": tasks * per_task, "tail": tail,
                     "wall": fixed + send + trace, "wall_tree_copy": fixed + tree + trace})
    return {"points": points, "rays": rays, "job_bytes": job_bytes, "per_core_rate": per_core, "tasks": tasks,
            "rows": rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("measured")
    parser.add_argument("--triangles", type=float, default=10e6)
    parser.add_argument("--rays", type=int, default=1024)
    parser.add_argument("--bounces", type=int, default=3)
    parser.add_argument("--cores", type=int, default=2, help="cores per machine (this machine's)")
    parser.add_argument("--bandwidth", type=float, default=117e6, help="bytes/s out of the client (1 GbE)")
    parser.add_argument("--rate", type=float, help="one-thread rays/s at the measured size (default: measured)")
    parser.add_argument("--rays-per-task", type=float, default=float(1 << 22))
    args = parser.parse_args()
    with open(args.measured) as f:
        measured = json.load(f)
    result = model(measured, args.triangles, args.rays, args.bounces, args.cores, args.bandwidth,
                   args.rate or measured["one_thread_rays_per_second"], (1, 4, 16, 64), args.rays_per_task)
    print(f"{result['points']:,.0f} points, {result['rays']:.3g} rays, job {result['job_bytes'] / 1e6:,.0f} MB, "
          f"{result['per_core_rate'] / 1e6:.2f} M rays/s per core, {result['tasks']:,} tasks")
    print("| machines | head (read, job, merge, write) | BVH | send job | trace | scheduling | last task "
          "| wall | wall, tree-shaped copy |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in result["rows"]:
        print(f"| {r['machines']} | {r['head']:.0f} s | {r['bvh']:.0f} s | {r['send']:.0f} s | {r['trace']:.0f} s "
              f"| {r['scheduling']:.1f} s | {r['tail']:.1f} s | {r['wall']:.0f} s ({r['wall'] / 60:.1f} min) "
              f"| {r['wall_tree_copy']:.0f} s |")


if __name__ == "__main__":
    main()

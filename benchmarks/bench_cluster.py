"""Issue 19's benchmark: --cluster local:2 (two worker processes, one thread each) against the plain
bake (two threads) on the 1M-triangle scene, with where the difference goes, and the serial parts
that the scaling model in docs/DISTRIBUTED.md rests on.

Suzanne subdivided 5 times on a plane (benchmarks/bench_scenes.py), baked in this process:
  plain   : bake_objects (read + BVH build, trace on 2 threads, compress, write);
  cluster : LocalCluster start, read (no BVH), job arrays + hash, scatter, the tasks (each worker
            builds its own BVH once), merge + compress, write.
Both results are compared bit for bit. Also measured: the job file's write and read, a BVH build
alone, and the one-thread ray rate (the model's per-ray cost).

Usage: .venv/bin/python benchmarks/bench_cluster.py [--rays 256] [--levels 5] [--json OUT]
"""

import argparse
import json
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)
# Nothing else at module level: LocalCluster's spawned workers import this file as __mp_main__.


def _seconds(function, *args, **kwargs):
    start = time.perf_counter()
    value = function(*args, **kwargs)
    return value, time.perf_counter() - start


def main():
    import bpy
    import numpy as np
    from bench_scenes import suzanne_on_plane
    from shprt_addon.blender.bake.bake_job import BakeJob
    from shprt_addon.blender.bake.remote_bake import SceneReading
    from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
    from shprt_addon.core.job.job_file import content_hash, read_job, write_job
    from shprt_addon.farm.dask_driver import DaskCluster, task_count
    from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
    from shprt_addon.raytrace.triangle_scene import TriangleScene

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--levels", type=int, default=5)
    parser.add_argument("--json")
    args = parser.parse_args()
    settings = TransferSettings(rays=args.rays)
    suzanne, ground = suzanne_on_plane(args.levels)
    objects = [suzanne, ground]
    depsgraph = bpy.context.evaluated_depsgraph_get()
    row = {"rays_per_point": args.rays, "load_average_before": os.getloadavg()[0]}
    # Warm-up: the first read evaluates the subdivision; both bakes below then read alike.
    SceneReading().prepare(objects, depsgraph, settings, None, None).discard()

    # ---- plain bake, phase by phase (what bake_objects does)
    start = time.perf_counter()
    job, row["plain_read_and_bvh"] = _seconds(BakeJob, objects, depsgraph, settings, workers=2)
    _, row["plain_trace_and_compress"] = _seconds(job.run)
    plain_rows = [w[2].copy() for w in job.writes]
    _, row["plain_write"] = _seconds(job.finish)
    row["plain_wall"] = time.perf_counter() - start
    row["points"], row["rays"] = job.total_points, job.rays
    row["triangles"] = int(job.occluder_geometry[1].shape[0])
    bpy.ops.ed.undo_push()

    # ---- cluster bake, phase by phase (what bake --cluster local:2 does)
    start = time.perf_counter()
    cluster, row["cluster_start"] = _seconds(DaskCluster, "local:2")
    try:
        reading = SceneReading()
        job, row["cluster_read"] = _seconds(reading.prepare, objects, depsgraph, settings, None, None)
        data, row["cluster_job_arrays"] = _seconds(reading.describe, job, None, None)
        _, row["cluster_hash"] = _seconds(content_hash, data)
        shared, row["cluster_scatter"] = _seconds(cluster.client.scatter, data, broadcast=True, hash=False)
        # The tasks: cluster.trace scatters again under its own key; its time minus one scatter is the tasks'.
        (rows, backend), traced = _seconds(cluster.trace, data)
        row["cluster_trace_with_scatter"] = traced
        row["cluster_tasks"] = task_count(data, cluster.worker_count())
        # Dask's own cost per task: as many trivial tasks as the bake had, submitted and gathered.
        trivial = [cluster.client.submit(int, k, pure=False) for k in range(row["cluster_tasks"])]
        _, row["trivial_tasks_round_trip"] = _seconds(cluster.client.gather, trivial)
        _, row["cluster_merge_and_compress"] = _seconds(job.run_traced, rows, backend)
        cluster_rows = [w[2].copy() for w in job.writes]
        _, row["cluster_write"] = _seconds(job.finish)
        row["cluster_wall"] = time.perf_counter() - start - row["cluster_scatter"] - row["cluster_hash"]
    finally:
        _, row["cluster_close"] = _seconds(cluster.close)
    row["bit_identical"] = all(np.array_equal(a, b) for a, b in zip(plain_rows, cluster_rows))
    row["ratio_cluster_over_plain"] = row["cluster_wall"] / row["plain_wall"]

    # ---- the model's serial parts and the one-thread ray rate
    occluder, row["bvh_build"] = _seconds(EmbreeOccluder, TriangleScene(data.occluder_vertices,
                                                                        data.occluder_triangles))
    sample = slice(0, min(data.point_count, 40000))
    _, one = _seconds(bake_transfer, data.points[sample], data.normals[sample], occluder, settings, workers=1)
    row["one_thread_rays_per_second"] = (sample.stop - sample.start) * args.rays / one
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "job.npz")
        _, row["job_write"] = _seconds(write_job, path, data)
        row["job_bytes"] = os.path.getsize(path)
        _, row["job_read_and_check"] = _seconds(read_job, path)
    row["load_average_after"] = os.getloadavg()[0]
    print(json.dumps(row, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(row, f, indent=2)


if __name__ == "__main__":
    main()

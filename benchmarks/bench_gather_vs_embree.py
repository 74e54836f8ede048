"""Issue 14's intersect benchmark: the bake's gather rays/s against raw embreex intersect rays/s.

Same scene (a UV sphere of about 20k triangles over a plane, built in numpy: no bpy), same
rays, same threads: the raw run replays exactly the rays one gather bounce traces
(recorded beforehand, untimed) through EmbreeScene.run(..., query='INTERSECT',
output=True), so the ratio measures everything the gather adds per ray: ray set-up,
the barycentric read of the hit triangle's vertex transfer, the albedo, the sums.
Two figures: ``query_ratio``, the bake's intersect query alone (its ray set-up, the
recording wrapper, the back-face test: what replaces the shadow pass's occlusion query),
and ``gather_ratio``, the whole bounce (the query plus the barycentric RGB gather of
bands**2 x 3 values at three corners per ray). Goal: >= 0.85. Each figure is the median of several alternating runs (a shared machine),
in wall-clock and in CPU seconds (``*_cpu_ratio``: process_time over all threads, paired run by run).

The bake's intersect goes through the compiled packet loop (rtcIntersect8, raytrace/packet_occlusion.py)
where it is built (``loop`` in the output says which), so the two ratios above then hold its gain as
well as the gather's cost. Beside them: ``raw_packets_intersect_rays_per_s``, the same recorded rays
through the packet loop alone (no RayHits, no recording wrapper), ``packets_ratio`` = that over raw
embreex, and ``query_over_packets`` / ``gather_over_packets``, the bake's figures over raw packets:
what the bake adds to its own loop. ``--embreex-loop`` makes the bake trace through embreex's loop
(``EmbreeOccluder(packets=False)``): then ``query_ratio`` and ``gather_ratio`` measure only what the
bake adds to embreex's loop, as before the packet loop.

``--inside`` bakes the sphere from inside (its normals reversed): every ray hits the sphere,
and a point's rays rarely hit the same triangle or vertex twice, so the gather's groupings
save nothing there (its hardest case; the default scene's plane, two triangles, is its easiest).

Usage: .venv/bin/python benchmarks/bench_gather_vs_embree.py [--rays 256] [--runs 5] [--bands 3] [--inside] [--embreex-loop]
"""

import argparse
import json
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from shprt_addon.core.bake.bounces import (GatherPoints, SurfaceAlbedo, _GatherBaker, _RecordingTracer,  # noqa: E402
                                           _run_blocks, gather_once)
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder  # noqa: E402
from shprt_addon.raytrace.triangle_scene import TriangleScene  # noqa: E402


def sphere_on_plane(rings=70):
    """(vertices, triangles, normals) of a UV sphere (2 * rings^2 triangles) resting over a plane."""
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, 2 * rings, endpoint=False)
    t_, p_ = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t_) * np.cos(p_), np.sin(t_) * np.sin(p_), np.cos(t_)], -1).reshape(-1, 3)
    v = np.concatenate([[[0, 0, 1]], ring, [[0, 0, -1]]])
    m, tris = 2 * rings, []
    for j in range(m):
        tris.append((0, 1 + j, 1 + (j + 1) % m))
        last = 1 + (rings - 2) * m
        tris.append((len(v) - 1, last + (j + 1) % m, last + j))
    for i in range(rings - 2):
        for j in range(m):
            a, b = 1 + i * m + j, 1 + i * m + (j + 1) % m
            tris += [(a, a + m, b), (b, a + m, b + m)]
    normals = v.copy()
    v = v + [0, 0, 1.05]
    plane = np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], float)
    tris = np.concatenate([np.array(tris), np.array([[0, 1, 2], [0, 2, 3]]) + len(v)])
    return np.concatenate([v, plane]), tris, np.concatenate([normals, np.tile([0, 0, 1.0], (4, 1))])


class _Recorder:
    """An intersector that keeps the rays of each block (to replay them untimed)."""

    def __init__(self, inner):
        self.inner, self.rays = inner, []
        self.name, self.centre, self.diagonal, self.to_unit = inner.name, inner.centre, inner.diagonal, inner.to_unit

    def intersect(self, origins, directions):
        self.rays.append((np.ascontiguousarray(origins), np.ascontiguousarray(directions)))
        return self.inner.intersect(origins, directions)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--bands", type=int, default=3)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--inside", action="store_true",
                        help="gather inside the sphere (normals reversed): every ray hits, few share a vertex")
    parser.add_argument("--embreex-loop", action="store_true",
                        help="the bake traces through embreex's loop, not the compiled packet loop")
    parser.add_argument("--json")
    args = parser.parse_args()
    v, t, n = sphere_on_plane()
    if args.inside:
        n = -n
    scene = TriangleScene(v, t)
    tracer = EmbreeOccluder(scene, packets=not args.embreex_loop)
    # The packet loop of the raw row: the bake's own where it uses it, else one more scene's.
    packet_tracer = tracer if tracer.loop == "packets" else EmbreeOccluder(scene)
    points = GatherPoints(v, n, t)
    settings = TransferSettings(bands=args.bands, rays=args.rays)
    albedo = SurfaceAlbedo.uniform(t.shape[0], (0.8, 0.6, 0.4))
    source = np.random.default_rng(0).uniform(0, 1, (v.shape[0], args.bands ** 2, 3))
    recorder = _Recorder(tracer)
    gather_once(points, recorder, settings, albedo, source, workers=1)
    total_rays = v.shape[0] * args.rays
    embree_scene = tracer._scene

    def raw():
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            list(pool.map(lambda r: embree_scene.run(r[0], r[1], query='INTERSECT', output=True), recorder.rays))

    def raw_packets():
        loop, pointer = packet_tracer._packets, packet_tracer._scene_pointer
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            list(pool.map(lambda r: loop.intersect(pointer, r[0], r[1]), recorder.rays))

    def gathered():
        gather_once(points, tracer, settings, albedo, source, workers=args.workers)

    side = _GatherBaker(points.positions, points.normals, _RecordingTracer(tracer), settings, 0)

    def queried():
        _run_blocks(v.shape[0], args.rays, 1 << 17, args.workers, side.hits, None)

    runs = [("raw", raw), ("query", queried), ("gather", gathered)]
    if packet_tracer.loop == "packets":
        runs.insert(1, ("packets", raw_packets))
    times, cpu = {name: [] for name, _ in runs}, {name: [] for name, _ in runs}
    for _ in range(args.runs):
        for name, run in runs:
            start, start_cpu = time.perf_counter(), time.process_time()
            run()
            times[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    raw_rate = total_rays / statistics.median(times["raw"])
    gather_rate = total_rays / statistics.median(times["gather"])
    query_rate = total_rays / statistics.median(times["query"])
    figures = {"scene": "inside the sphere" if args.inside else "sphere over a plane", "triangles": int(t.shape[0]), "points": int(v.shape[0]), "rays_per_point": args.rays,
               "bands": args.bands, "workers": args.workers, "raw_intersect_rays_per_s": raw_rate,
               "query_rays_per_s": query_rate, "query_ratio": query_rate / raw_rate,
               "gather_rays_per_s": gather_rate, "gather_ratio": gather_rate / raw_rate,
               # The same ratios in CPU seconds of the process (all threads), paired run by run:
               # less disturbed by other jobs on a shared machine.
               "query_cpu_ratio": statistics.median(r / q for r, q in zip(cpu["raw"], cpu["query"])),
               "gather_cpu_ratio": statistics.median(r / g for r, g in zip(cpu["raw"], cpu["gather"])),
               "loop": tracer.loop, "load_average": os.getloadavg()[0]}
    if "packets" in times:
        packets_rate = total_rays / statistics.median(times["packets"])
        figures.update({
            "raw_packets_intersect_rays_per_s": packets_rate, "packets_ratio": packets_rate / raw_rate,
            "packets_cpu_ratio": statistics.median(r / p for r, p in zip(cpu["raw"], cpu["packets"])),
            "query_over_packets": query_rate / packets_rate, "gather_over_packets": gather_rate / packets_rate})
    print(json.dumps(figures, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=1)


if __name__ == "__main__":
    main()

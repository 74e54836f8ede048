"""Issue 14's timing: seconds per diffuse bounce against the shadow-only bake of the same scene.

Suzanne subdivided ``--levels`` times resting on a grid (benchmarks/bench_scenes.py), baked as
one group (Suzanne and the ground), once with --bounces 0 and then with 1 .. --max-bounces.
A bake with N bounces first bakes the direct transfer of every point of the ray scene (the
baked objects' and, were there any, the occluders' and the back twins'), then gathers N
times; the cost of bounce N is t(N) - t(N - 1). Each figure is the median of --runs bakes.

The bake traces through the compiled packet loop where it is built (rtcOccluded8 for the shadow-only
bake, rtcIntersect8 for every ray of a bake with bounces; raytrace/packet_occlusion.py): ``loop``
in the output says which. ``--embreex-loop`` makes every query use embreex's own loop instead (the
same bits, for the comparison).

Usage: .venv/bin/python benchmarks/bench_bounce_time.py [--levels 2] [--rays 256] [--max-bounces 3] [--embreex-loop]
"""

import argparse
import json
import os
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake.bounces import BounceSettings  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402
from shprt_addon.raytrace import embree_occluder, packet_occlusion  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=2)
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--max-bounces", type=int, default=3)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--workers", type=int, default=None,
                        help="tracing threads (default: the CPU count); 1 is steadier on a loaded machine")
    parser.add_argument("--embreex-loop", action="store_true",
                        help="trace through embreex's loop, not the compiled packet loop")
    parser.add_argument("--json")
    args = parser.parse_args()
    if args.embreex_loop:
        embree_occluder.packet_loop = lambda: None       # what EmbreeOccluder asks for its loop
    loop = "packets" if not args.embreex_loop and packet_occlusion.packet_loop() is not None else "embreex"
    suzanne, ground = suzanne_on_plane(args.levels)
    settings = TransferSettings(bands=3, rays=args.rays)
    rows = []
    for bounces in range(args.max_bounces + 1):
        seconds, rays = [], 0
        for _ in range(args.runs):
            result = bake_objects([suzanne, ground], bpy.context.evaluated_depsgraph_get(), settings,
                                  bounces=BounceSettings(bounces), workers=args.workers)
            seconds.append(result.seconds)
            rays = result.rays
        rows.append({"bounces": bounces, "seconds": statistics.median(seconds), "rays": int(rays)})
    base = rows[0]["seconds"]
    for previous, row in zip([None] + rows, rows):
        row["ratio_to_shadow_only"] = row["seconds"] / base
        row["this_bounce_seconds"] = None if previous is None else row["seconds"] - previous["seconds"]
    figures = {"vertices": len(suzanne.data.vertices) + len(ground.data.vertices), "rays_per_point": args.rays,
               "workers": args.workers, "loop": loop, "load_average": os.getloadavg()[0],
               "rows": rows}
    print(json.dumps(figures, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=1)


if __name__ == "__main__":
    main()

"""How long the staleness check takes (issue 12, item 4): it runs after every edit, for the panel.

Suzanne subdivided 4 times (126k vertices, 504k corners) on a plane, baked together
with 4 rays; then the check (blender/scene/staleness.stale_reason) of each object,
fresh and after Suzanne moves 3 m, best of --repeat runs. The check before issue 12
took 0.61 s for Suzanne (reading and sampling its whole mesh again) and found the
ground fresh after the move.

Usage: .venv/bin/python benchmarks/bench_stale_check.py [--levels 4] [--repeat 5] [--json OUT]
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.staleness import stale_reason  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402


def best_check(obj, repeat):
    """(best seconds, reason) of stale_reason on a fresh depsgraph each time, as after an edit."""
    times, reason = [], None
    for _ in range(repeat):
        bpy.context.view_layer.update()
        start = time.perf_counter()
        reason = stale_reason(obj, obj.data["shprt"].to_dict(), bpy.context.evaluated_depsgraph_get())
        times.append(time.perf_counter() - start)
    return min(times), reason


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json")
    args = parser.parse_args()
    suzanne, ground = suzanne_on_plane(args.levels)
    bake_objects([suzanne, ground], bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=4))
    figures = {"vertices": len(suzanne.data.vertices), "corners": len(suzanne.data.loops)}
    for when in ("fresh", "moved"):
        if when == "moved":
            suzanne.location.x += 3.0
        for obj in (suzanne, ground):
            seconds, reason = best_check(obj, args.repeat)
            figures[f"{when}_{obj.name}"] = {"seconds": seconds, "stale": bool(reason)}
            print(f"{when:5} {obj.name:10} {seconds * 1000:7.1f} ms  {reason or 'fresh'}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)


if __name__ == "__main__":
    main()

"""The first bake in a process against the next ones: wall, user and kernel (sys) time, page faults, stages.

A command-line bake is always the first bake of its process; memory the kernel has not yet
given the process is where transparent huge pages cost (core/bake/huge_pages.py). Scene:
Suzanne subdivided ``--levels`` times over a plane (bench_scenes.py; 5: 1M triangles), baked
``--bakes`` times in one process at ``--rays`` rays (1: the fixed cost alone).

Usage: .venv/bin/python benchmarks/measure_first_bake.py [--rays 1] [--levels 5] [--bakes 2]
"""

import argparse
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_scenes import suzanne_on_plane  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402


def usage():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime, r.ru_stime, r.ru_minflt


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rays", type=int, default=1)
    parser.add_argument("--levels", type=int, default=5)
    parser.add_argument("--bakes", type=int, default=2)
    args = parser.parse_args()
    suzanne, ground = suzanne_on_plane(args.levels)
    settings = TransferSettings(rays=args.rays)
    for number in range(args.bakes):
        before, start = usage(), time.perf_counter()
        result = bake_objects([suzanne, ground], bpy.context.evaluated_depsgraph_get(), settings)
        wall, after = time.perf_counter() - start, usage()
        print(f"bake {number + 1}: wall {wall:.2f} s, user {after[0] - before[0]:.2f} s, sys {after[1] - before[1]:.2f} s, "
              f"{after[2] - before[2]:,} page faults; " + ", ".join(f"{k} {v:.3f}" for k, v in result.stages.items())
              + f" s (load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()

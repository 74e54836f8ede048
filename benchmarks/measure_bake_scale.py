"""Issue 12's scene figures: far-away geometry, a tiny object on a huge plane, a room of separate walls.

    .venv/bin/python benchmarks/measure_bake_scale.py [far-cube] [tiny-suzanne] [room] [--rays 256]

- far-cube: Suzanne (subdivided twice, smooth) baked alone, then again with a 1 cm cube 10 km
  away in the occluder collection: the share of vertices whose AO changes by more than 0.05,
  and the mean AO both times (before the local ray lift: 39 %, 0.815 -> 0.901).
- tiny-suzanne: the same Suzanne 2 cm across baked together with a 10 km plane: the zero-area
  note and Suzanne's AO minimum (before: 15744 triangles ignored, minimum 0 -> 0.41).
- room: a closed 4 m room of six separate 10 x 10 grids touching at their edges, Suzanne
  inside: the largest wall AO and the share of wall vertices above 0.01 (before: 0.754, 10.7 %;
  Cycles' AO bake and a welded room give 0).
"""

import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import bpy  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.attributes import AO_NAME  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402

#: A change of AO larger than this counts as "changed" (the issue's figure).
CHANGED_AO = 0.05
#: A wall vertex of a closed room with AO above this counts as leaking.
LEAK_AO = 0.01


def ao_of(obj):
    attribute = obj.data.attributes[AO_NAME]
    out = np.empty(len(attribute.data) * 4, dtype=np.float32)
    attribute.data.foreach_get("color", out)
    return out.reshape(-1, 4)[:, 0].astype(np.float64)


def suzanne(size=2.0, location=(0.0, 0.0, 0.0), levels=2):
    bpy.ops.mesh.primitive_monkey_add(size=size, location=location, rotation=(-0.35, 0.0, 0.3))
    obj = bpy.context.object
    modifier = obj.modifiers.new("Subdivision", 'SUBSURF')
    modifier.levels = modifier.render_levels = levels
    bpy.ops.object.modifier_apply(modifier="Subdivision")
    obj.data.shade_smooth()
    return obj


#: Extra TransferSettings fields (--ulps sets offset_ulps), for measuring the float32 floor.
SETTINGS = {}


def bake(objects, rays, occluders=None):
    return bake_objects(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=rays, **SETTINGS),
                        occluders)


def far_cube(rays):
    bpy.ops.wm.read_homefile(use_empty=True)
    monkey = suzanne()
    bake([monkey], rays)
    alone = ao_of(monkey)
    bpy.ops.mesh.primitive_cube_add(size=0.01, location=(1e4, 0.0, 0.0))
    far = bpy.data.collections.new("Far")
    bpy.context.scene.collection.children.link(far)
    far.objects.link(bpy.context.object)
    bake([monkey], rays, far)
    beside = ao_of(monkey)
    changed = float(np.mean(np.abs(beside - alone) > CHANGED_AO))
    print(f"far-cube: {100 * changed:.1f}% of {alone.size} vertices change AO by > {CHANGED_AO}; "
          f"mean AO {alone.mean():.3f} alone, {beside.mean():.3f} with a 1 cm cube 10 km away")


def tiny_suzanne(rays):
    bpy.ops.wm.read_homefile(use_empty=True)
    monkey = suzanne()
    bake([monkey], rays)
    alone = ao_of(monkey)
    bpy.ops.wm.read_homefile(use_empty=True)
    monkey = suzanne(size=0.02, location=(0.0, 0.0, 0.01))
    bpy.ops.mesh.primitive_plane_add(size=1e4)
    plane = bpy.context.object
    result = bake([monkey, plane], rays)
    tiny = ao_of(monkey)
    notes = [n for n in result.notes if "zero-area" in n] or ["no zero-area note"]
    print(f"tiny-suzanne: {notes[0]}; Suzanne's AO min {tiny.min():.3f} mean {tiny.mean():.3f} "
          f"(2 m Suzanne alone: min {alone.min():.3f} mean {alone.mean():.3f})")


#: The room's walls: (location, rotation) of a +Z grid turned to face the inside.
ROOM_WALLS = {
    "floor": ((0, 0, -2), (0, 0, 0)), "ceiling": ((0, 0, 2), (math.pi, 0, 0)),
    "west": ((-2, 0, 0), (0, math.pi / 2, 0)), "east": ((2, 0, 0), (0, -math.pi / 2, 0)),
    "south": ((0, -2, 0), (-math.pi / 2, 0, 0)), "north": ((0, 2, 0), (math.pi / 2, 0, 0)),
}


def room(rays):
    bpy.ops.wm.read_homefile(use_empty=True)
    walls = []
    for name, (location, rotation) in ROOM_WALLS.items():
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=10, y_subdivisions=10, size=4.0, location=location,
                                        rotation=rotation)
        bpy.context.object.name = name
        walls.append(bpy.context.object)
    monkey = suzanne(size=1.5)
    bake(walls + [monkey], rays)
    ao = np.concatenate([ao_of(w) for w in walls])
    worst = max(walls, key=lambda w: ao_of(w).max())
    print(f"room: wall AO max {ao.max():.3f} (on '{worst.name}'), {100 * np.mean(ao > LEAK_AO):.1f}% of "
          f"{ao.size} wall vertices above {LEAK_AO}; Suzanne's mean AO {ao_of(monkey).mean():.3f}")


SCENES = {"far-cube": far_cube, "tiny-suzanne": tiny_suzanne, "room": room}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", help=f"any of {', '.join(SCENES)} (default: all)")
    parser.add_argument("--rays", type=int, default=256)
    parser.add_argument("--ulps", type=float, help="the float32 floor of the ray lift (default: the bake's)")
    args = parser.parse_args()
    if args.ulps is not None:
        SETTINGS["offset_ulps"] = args.ulps
    unknown = sorted(set(args.scenes) - set(SCENES))
    if unknown:
        parser.error(f"unknown scene(s) {', '.join(unknown)}: choose from {', '.join(SCENES)}")
    for name in args.scenes or SCENES:
        SCENES[name](args.rays)


if __name__ == "__main__":
    main()

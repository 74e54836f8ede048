"""Subprocess body of test_registration.py: register and unregister shprt_addon several
times, directly and through addon_utils, recording what is hooked into Blender after each.

Prints one line ``RESULT {json}`` for the test to read.
Usage: python register_cycles.py REPO
"""

import json
import os
import sys

repo = sys.argv[1]
sys.path[:0] = [repo, os.path.join(repo, "tests", "blender")]

import bpy  # noqa: E402
import addon_utils  # noqa: E402

from addon_state import hooks  # noqa: E402

PACKAGE = "shprt_addon"


def state():
    return hooks(PACKAGE, cli_command="shprt")


def exercise():
    """Touch what a user touches, so that hooks made on first use (timers, handlers) exist too:
    every boolean and enum setting of scene.shprt changed and changed back (their update
    callbacks run), and a depsgraph update with a world and a mesh in the scene."""
    settings = bpy.context.scene.shprt
    for prop in settings.bl_rna.properties:
        if prop.is_readonly or prop.identifier == "rna_type":
            continue
        name = prop.identifier
        if prop.type == 'BOOLEAN' and not prop.is_array:
            old = getattr(settings, name)
            setattr(settings, name, not old)
            setattr(settings, name, old)
        elif prop.type == 'ENUM' and not prop.is_enum_flag:
            old = getattr(settings, name)
            for item in prop.enum_items:
                setattr(settings, name, item.identifier)
            setattr(settings, name, old)
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("cycle world")
    mesh = bpy.data.meshes.new("cycle mesh")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    scene.collection.objects.link(bpy.data.objects.new("cycle object", mesh))
    bpy.context.view_layer.update()


result = {"before": state(), "cycles": []}
import shprt_addon  # noqa: E402

for i in range(3):
    shprt_addon.register()
    exercise()
    during = state()
    shprt_addon.unregister()
    result["cycles"].append({"how": "register()", "during": during, "after": state()})
    bpy.ops.wm.read_homefile(use_empty=True)

for i in range(2):
    module = addon_utils.enable(PACKAGE, default_set=True)
    exercise()
    during = state()
    addon_utils.disable(PACKAGE, default_set=True)
    result["cycles"].append({"how": "addon_utils", "enabled": module is not None, "during": during,
                             "after": state()})
    bpy.ops.wm.read_homefile(use_empty=True)

# register() first, then enabled (as cli.main does after the test suite's fixture), then disabled.
shprt_addon.register()
addon_utils.enable(PACKAGE, default_set=True)
during = state()
addon_utils.disable(PACKAGE, default_set=True)
result["cycles"].append({"how": "register() then addon_utils", "during": during, "after": state()})

print("RESULT " + json.dumps(result))

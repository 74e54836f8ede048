"""Subprocess body of test_extension_install.py: install a built zip the way Blender's
"Install from Disk" does, then use the installed add-on (not the repository's package).

Run with BLENDER_USER_RESOURCES pointing at an empty folder, from a folder where
``shprt_addon`` is not importable. Prints one line ``RESULT {json}``.
Usage: python install_extension.py ZIP WORK_DIR TESTS_BLENDER_DIR
"""

import importlib
import importlib.machinery
import json
import os
import sys

zip_path, work, helpers = sys.argv[1:4]
sys.path.insert(0, helpers)
EXTENSIONS = os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions")
WHEEL_SITE = os.path.join(EXTENSIONS, ".local", "lib", f"python{sys.version_info[0]}.{sys.version_info[1]}",
                          "site-packages")


class OnlyTheShippedEmbreex:
    """The test venv has embreex too; hide it, so that a bake proves the zip's wheel works."""

    def find_spec(self, name, path=None, target=None):
        if name != "embreex":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, [WHEEL_SITE])
        if spec is None:
            raise ModuleNotFoundError(f"embreex is not in the extension's site-packages {WHEEL_SITE}")
        return spec


sys.meta_path.insert(0, OnlyTheShippedEmbreex())

import bpy  # noqa: E402
import addon_utils  # noqa: E402

from addon_state import hooks  # noqa: E402

NAME = "bl_ext.user_default.shprt"
result = {}
result["install"] = sorted(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo='user_default', enable_on_install=True))
result["enabled"] = NAME in bpy.context.preferences.addons
addon = sys.modules.get(NAME)
result["module_file"] = getattr(addon, "__file__", None)
result["wheel_installed"] = os.path.isdir(os.path.join(WHEEL_SITE, "embreex"))
result["hooks_enabled"] = hooks(NAME, cli_command="shprt")
result["bake_operator_module"] = bpy.types.SHPRT_OT_bake.__module__ if hasattr(bpy.types, "SHPRT_OT_bake") else None

# The operator on a small scene: a grid with a cube on it, both selected.
bpy.ops.wm.read_homefile(use_empty=True)
scene = bpy.context.scene
bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=4.0)
bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, 0.5))
for obj in scene.objects:
    obj.select_set(True)
bpy.context.view_layer.objects.active = scene.objects[0]
scene.shprt.rays = 32
result["bake"] = sorted(bpy.ops.shprt.bake())
result["baked"] = {o.name: "SHPRT_T0" in o.data.attributes for o in scene.objects}
embreex = sys.modules.get("embreex")
result["embreex_file"] = getattr(embreex, "__file__", None)
# The packet loop the linux-x64 zip carries (where the build compiled it), loaded from the install.
packets = importlib.import_module(NAME + ".raytrace.packet_occlusion")
result["packet_library"] = packets.LIBRARY_PATH if os.path.exists(packets.LIBRARY_PATH) else None
result["packet_loop"] = packets.packet_loop() is not None

# The command line through the handler the add-on registered for `blender -c shprt`.
scene_file = os.path.join(work, "scene.blend")
baked_file = os.path.join(work, "baked.blend")
bpy.ops.shprt.clear()
bpy.ops.wm.save_as_mainfile(filepath=scene_file)
cli = importlib.import_module(NAME + ".cli")
registration = importlib.import_module(NAME + ".blender.ui.registration")
result["cli_handle_set"] = registration._cli_handle is not None
result["cli_bake"] = cli.blender_command(["bake", scene_file, "--rays", "16", "--save", baked_file])
result["cli_usage_error"] = cli.blender_command(["bake"])
bpy.ops.wm.open_mainfile(filepath=baked_file)
result["cli_baked"] = {o.name: "SHPRT_T0" in o.data.attributes for o in bpy.context.scene.objects}
result["still_enabled"] = NAME in bpy.context.preferences.addons

addon_utils.disable(NAME, default_set=True)
result["hooks_disabled"] = hooks(NAME, cli_command="shprt")
result["repo_package_imported"] = "shprt_addon" in sys.modules
print("RESULT " + json.dumps(result))

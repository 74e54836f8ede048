"""Registering the Blender layer: one classes tuple, unregistered in reverse, and the
``blender -c shprt ...`` command line."""

import bpy

from ..preview import live as preview_live
from . import light_source_list, operators, panel, properties

classes = properties.classes + operators.classes + light_source_list.classes + panel.classes

CLI_COMMAND = "shprt"

#: The handle bpy.utils.register_cli_command gave back; None while not registered.
_cli_handle = None


def register():
    global _cli_handle
    if is_registered():          # enabling through addon_utils after a direct register()
        return
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register()
    preview_live.register()
    from ...cli import blender_command
    _cli_handle = bpy.utils.register_cli_command(CLI_COMMAND, blender_command)


def unregister():
    global _cli_handle
    if not is_registered():
        return
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    preview_live.unregister()
    properties.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)


def is_registered():
    return hasattr(bpy.types.Scene, "shprt")

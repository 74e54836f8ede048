"""Registering the Blender layer: one classes tuple, unregistered in reverse."""

import bpy

from . import operators, panel, properties

classes = properties.classes + operators.classes + panel.classes


def register():
    if is_registered():          # enabling through addon_utils after a direct register()
        return
    for cls in classes:
        bpy.utils.register_class(cls)
    properties.register()


def unregister():
    if not is_registered():
        return
    properties.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)


def is_registered():
    return hasattr(bpy.types.Scene, "shprt")

"""Operators of the add-on (bake and clear arrive with the Bake issue)."""

import bpy

from .light_projection import project_scene_light
from .light_store import store_light
from .world_reader import WorldError


class SHPRT_OT_project_world(bpy.types.Operator):
    """Project the scene's world (or the HDRI file in the settings) into SH light coefficients"""

    bl_idname = "shprt.project_world"
    bl_label = "Project World"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def execute(self, context):
        scene = context.scene
        try:
            light, windowed, report = project_scene_light(scene)
        except (WorldError, ValueError) as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        low = report["windowed_irradiance_range"]["min_luminance"]
        store_light(scene, windowed, light.origin, low)
        for note in light.notes:
            self.report({'WARNING'}, note)
        if low < 0:
            self.report({'WARNING'}, f"the {scene.shprt.bands}-band light rings: its irradiance "
                                     f"goes down to {low:.4g}; try a deringing window")
        self.report({'INFO'}, f"projected {light.origin} to {scene.shprt.bands} bands")
        return {'FINISHED'}


classes = (SHPRT_OT_project_world,)

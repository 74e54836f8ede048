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



class SHPRT_OT_bake(bpy.types.Operator):
    """Bake SH transfer of the selected mesh objects, as one group that shadows itself"""

    bl_idname = "shprt.bake"
    bl_label = "Bake Selected"
    bl_options = {'REGISTER', 'UNDO'}

    make_single_user: bpy.props.BoolProperty(
        name="Make Single User",
        description="Give objects that share a mesh their own copy, so that each can hold its own transfer",
        default=False)
    apply_modifiers: bpy.props.BoolProperty(
        name="Apply Modifiers",
        description="Apply modifiers that change the topology of baked objects before baking",
        default=False)

    @classmethod
    def poll(cls, context):
        return any(o.type == 'MESH' for o in context.selected_objects)

    def execute(self, context):
        from ..core.transfer import BakeCancelled, TransferSettings
        from .bake_geometry import BakeInputError
        from .bake_runner import bake_objects

        scene = context.scene
        s = scene.shprt
        objects = [o for o in context.selected_objects if o.type == 'MESH']
        try:
            settings = TransferSettings(bands=s.bands, rays=s.rays, sampler=s.sampler.lower(), seed=s.seed)
        except ValueError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        wm = context.window_manager
        wm.progress_begin(0, 1000)
        try:
            result = bake_objects(objects, context.evaluated_depsgraph_get(), settings, s.occluders,
                                  self.make_single_user, self.apply_modifiers,
                                  progress=lambda done, total: wm.progress_update(int(1000 * done / max(total, 1))))
        except (BakeInputError, ValueError, FloatingPointError) as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        except BakeCancelled:
            self.report({'WARNING'}, "bake cancelled; nothing was changed")
            return {'CANCELLED'}
        finally:
            wm.progress_end()
        for note in result.notes:
            self.report({'WARNING'}, note)
        self.report({'INFO'}, f"baked {len(result.objects)} object(s): {result.rays:,} rays in "
                              f"{result.seconds:.2f} s ({result.rays / max(result.seconds, 1e-9) / 1e6:.2f} M rays/s, "
                              f"{result.backend})")
        return {'FINISHED'}


class SHPRT_OT_clear(bpy.types.Operator):
    """Remove this add-on's attributes and bake metadata from the selected meshes"""

    bl_idname = "shprt.clear"
    bl_label = "Clear"
    bl_options = {'REGISTER', 'UNDO'}

    @classmethod
    def poll(cls, context):
        return any(o.type == 'MESH' for o in context.selected_objects)

    def execute(self, context):
        from .bake_attributes import clear_bake
        meshes = {o.data for o in context.selected_objects if o.type == 'MESH'}
        removed = sum(clear_bake(mesh) for mesh in meshes)
        self.report({'INFO'}, f"removed {removed} attribute(s) from {len(meshes)} mesh(es)")
        return {'FINISHED'}


classes = (SHPRT_OT_project_world, SHPRT_OT_bake, SHPRT_OT_clear)

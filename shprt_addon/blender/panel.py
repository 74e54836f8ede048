"""The sidebar panel (View3D > N > SH PRT). The full UI arrives with the UI issue."""

import bpy


class SHPRT_PT_main(bpy.types.Panel):
    bl_label = "SH PRT"
    bl_idname = "SHPRT_PT_main"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "SH PRT"

    def draw(self, context):
        settings = context.scene.shprt
        layout = self.layout
        layout.use_property_split = True
        layout.prop(settings, "bands")
        layout.prop(settings, "light_source")
        if settings.light_source == 'HDRI':
            layout.prop(settings, "hdri_path")
        layout.prop(settings, "window")
        layout.operator("shprt.project_world", icon='WORLD')
        layout.separator()
        layout.prop(settings, "rays")
        layout.prop(settings, "sampler")
        layout.prop(settings, "seed")
        layout.prop(settings, "occluders")
        row = layout.row(align=True)
        row.operator("shprt.bake", icon='RENDER_STILL')
        row.operator("shprt.clear", icon='X')
        if settings.light_bands:
            box = layout.box()
            box.label(text=f"Light: {settings.light_bands} bands", icon='LIGHT_SUN')
            box.label(text=settings.light_origin)
            if settings.light_min_irradiance < 0:
                box.label(text=f"Rings: min irradiance {settings.light_min_irradiance:.3g}", icon='ERROR')


classes = (SHPRT_PT_main,)

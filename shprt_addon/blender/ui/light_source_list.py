"""The panel's scene lights: a list of the stored sources (toggle, factor, how far from distant),
and the operator that projects the scene's lights into them."""

import bpy

from ...core.lights.sources import DISTANT_WARNING_DEGREES

TYPE_ICONS = {"SUN": 'LIGHT_SUN', "POINT": 'LIGHT_POINT', "SPOT": 'LIGHT_SPOT', "AREA": 'LIGHT_AREA'}


class SHPRT_UL_light_sources(bpy.types.UIList):
    """One row per stored scene light: on/off, name, strength factor"""

    bl_idname = "SHPRT_UL_light_sources"

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0, flt_flag=0):
        row = layout.row(align=True)
        row.prop(item, "enabled", text="")
        far = item.angle_from_distant > DISTANT_WARNING_DEGREES
        row.label(text=item.name, icon='ERROR' if far else TYPE_ICONS.get(item.light_type, 'LIGHT'))
        row.prop(item, "factor", text="")


class SHPRT_OT_project_lights(bpy.types.Operator):
    """Project the scene's lights that render into SH light sources, seen from the centre of the selected
    meshes' bounds (every visible mesh when none is selected), and add them to the stored light; with
    Light Centre = Each Object, also from each mesh's own centre, stored on the mesh"""

    bl_idname = "shprt.project_lights"
    bl_label = "Project Lights"
    bl_options = {'REGISTER', 'UNDO'}

    def execute(self, context):
        import numpy as np
        from ..scene.light_sources import (group_bounds_centre, group_points, project_lights, scene_lights,
                                           why_light_does_not_render)
        from ..scene.light_store import store_light_sources, stored_light
        from ..scene.object_lights import clear_object_light, project_object_lights, store_object_light
        scene = context.scene
        objects = [o for o in context.selected_objects if o.type == 'MESH'] or \
            [o for o in scene.objects if o.type == 'MESH' and o.visible_get()]
        try:
            lights = scene_lights(scene)
            projected = project_lights(lights, group_bounds_centre(objects), scene.shprt.bands,
                                       group_points(objects))
            own = project_object_lights(lights, objects, scene.shprt.bands) \
                if scene.shprt.light_centre == 'OBJECT' else {}
            store_light_sources(scene, projected)
            for obj in objects:          # each object's own light, or none (it shows the group's)
                if obj.name in own:
                    store_object_light(scene, obj, own[obj.name])
                else:
                    clear_object_light(obj.data)
        except ValueError as error:
            self.report({'ERROR'}, str(error))
            return {'CANCELLED'}
        light = stored_light(scene)
        if light is not None:
            from ..preview.material import update_preview_light
            update_preview_light(light)
        for p in projected:
            for note in p["notes"] + ([p["warning"]] if p["warning"] and not own else []):
                self.report({'WARNING'}, note)
        for name, parts in own.items():
            for p in parts:
                if p["warning"]:
                    self.report({'WARNING'}, f"object '{name}': {p['warning']}")
        for p in projected:
            if not np.any(p["coefficients"]):
                self.report({'WARNING'}, f"light '{p['name']}' adds nothing to the stored light (its strength "
                                         f"or colour is 0, or it does not reach the centre it is seen from)")
        left_out = [(o.name, why_light_does_not_render(o, context.view_layer)) for o in scene.objects
                    if o.type == 'LIGHT' and why_light_does_not_render(o, context.view_layer)]
        if left_out:
            shown = "; ".join(f"'{name}' ({why})" for name, why in left_out[:3]) + ("; ..." if len(left_out) > 3 else "")
            self.report({'WARNING'}, f"{len(left_out)} light(s) left out because they do not render: {shown}")
        self.report({'INFO'}, f"projected {len(projected)} light(s) to {scene.shprt.bands} bands")
        return {'FINISHED'}


def draw_light_sources(layout, settings):
    """The sources list under the panel's Light box (nothing but the button when none is stored)."""
    layout.prop(settings, "light_centre")
    layout.operator("shprt.project_lights", icon='LIGHT')
    if len(settings.light_sources) == 0:
        return
    layout.template_list("SHPRT_UL_light_sources", "", settings, "light_sources", settings,
                         "light_sources_index", rows=3)
    far = [s.name for s in settings.light_sources if s.angle_from_distant > DISTANT_WARNING_DEGREES]
    if far:
        layout.label(text=f"Near the baked objects (> {DISTANT_WARNING_DEGREES:g} degrees): {', '.join(far)}",
                     icon='ERROR')
    gone = gone_light_sources(settings)
    if gone:
        layout.label(text=f"Not in the scene any more, still in the stored light: {', '.join(gone)} "
                          f"(Project Lights again, or turn it off)", icon='ERROR')


def gone_light_sources(settings):
    """Names of the stored sources whose light (or, for an instanced one 'Instancer/Light', whose instancer)
    is no longer an object of the scene: deleting a light does not take it out of the stored light."""
    from ..scene.light_sources import INSTANCE_SEPARATOR
    objects = settings.id_data.objects
    return [s.name for s in settings.light_sources
            if s.name not in objects and s.name.split(INSTANCE_SEPARATOR)[0] not in objects]


classes = (SHPRT_UL_light_sources, SHPRT_OT_project_lights)

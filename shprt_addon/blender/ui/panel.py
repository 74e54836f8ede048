"""The sidebar panel (View3D > Sidebar > SH PRT): light, bake, storage, preview, export, per-object figures."""

import bpy

from ...raytrace.traversal import DEFAULT_TRAVERSAL
from ..scene.attributes import METADATA_KEY
from ..scene.texel_images import TEXELS_METADATA_KEY
from .light_source_list import draw_light_sources


def _record(obj, key):
    """obj's mesh's ``key`` custom property when it is a dictionary (an ID property group), else None (not a
    mesh, absent, or a property of that name the user set by hand: not a bake)."""
    if obj is None or obj.type != 'MESH':
        return None
    value = obj.data.get(key)
    return value if hasattr(value, "to_dict") else None


def _metadata(obj, key):
    """obj's mesh's ``key`` bake record as a dict, or None (_record)."""
    value = _record(obj, key)
    return None if value is None else value.to_dict()


def bake_kind(obj):
    """'vertices' when obj's mesh holds a vertex bake, else 'texels' when it holds a texel bake, else ''.
    Read for every object of the scene at each redraw (objects_showing_bake): it converts nothing."""
    if _record(obj, METADATA_KEY) is not None:
        return "vertices"
    return "texels" if _record(obj, TEXELS_METADATA_KEY) is not None else ""


def bake_status(obj):
    """(metadata dict or None, stale reason or '') of an object's bake, vertex or texel, for the panel
    (a texel bake's metadata has "target": "texels")."""
    kind = bake_kind(obj)
    if not kind:
        return None, ""
    metadata = _metadata(obj, METADATA_KEY if kind == "vertices" else TEXELS_METADATA_KEY)
    if obj.mode == 'EDIT':
        # In Edit Mode the evaluated mesh holds none of the mesh's arrays (the edit mesh reaches them when
        # Edit Mode is left): every check would say "edited", a fresh bake too. The panel says so instead.
        return metadata, ""
    from ..preview.live import stale_reason_cached
    return metadata, stale_reason_cached(obj)


def objects_showing_bake(scene):
    """Names of the scene's baked objects whose material shows the bake (the SHPRT Preview group, or a
    texel bake's texel preview)."""
    from ..preview.material import shows_preview
    from ..scene.materials import is_texel_preview

    def shows(obj):
        kind = bake_kind(obj)
        if kind == "vertices":
            return shows_preview(obj)
        return kind == "texels" and bool(obj.material_slots) and is_texel_preview(obj.material_slots[0].material)
    return [o.name for o in scene.objects if o.type == 'MESH' and shows(o)]


def draw_shown(layout, scene):
    """Which objects show the bake in the viewport."""
    shown = objects_showing_bake(scene)
    if shown:
        names = ", ".join(shown[:4]) + (f" and {len(shown) - 4} more" if len(shown) > 4 else "")
        layout.label(text=f"Showing the bake: {names}", icon='HIDE_OFF')
    else:
        layout.label(text="No object shows the bake", icon='HIDE_ON')


class SHPRT_PT_main(bpy.types.Panel):
    bl_label = "SH PRT"
    bl_idname = "SHPRT_PT_main"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "SH PRT"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.shprt
        layout.operator_menu_enum("shprt.apply_preset", "preset", text="Presets", icon='PRESET')

        box = layout.box()
        box.label(text="Light", icon='WORLD')
        box.prop(settings, "light_source")
        if settings.light_source == 'HDRI':
            box.prop(settings, "hdri_path")
        box.prop(settings, "bands")
        box.prop(settings, "window")
        box.prop(settings, "live_light")
        box.operator("shprt.project_world", icon='WORLD_DATA')
        if settings.light_bands:
            col = box.column(align=True)
            col.label(text=f"{settings.light_bands} bands: {settings.light_origin}")
            if settings.light_min_irradiance < 0:
                col.label(text=f"Rings: irradiance down to {settings.light_min_irradiance:.3g}", icon='ERROR')
        draw_light_sources(box, settings)           # scene lights: list, toggles, factors

        box = layout.box()
        box.label(text="Bake", icon='RENDER_STILL')
        box.prop(settings, "target_error")
        if settings.target_error > 0:
            box.label(text="Chosen: the bands for all, rays and method per object", icon='INFO')
        box.prop(settings, "rays")
        box.prop(settings, "sampler")
        box.prop(settings, "traversal")
        # Fit is for vertices (texels are traced where they are); a texel bake shows it only while it is not
        # Point, as the bake then refuses it by name: it must be on view to be set back.
        if settings.bake_target == 'VERTICES' or settings.fit != 'POINT':
            box.prop(settings, "fit")
        box.prop(settings, "denoise")
        box.prop(settings, "seed")
        box.prop(settings, "bounces")
        if settings.bounces:
            box.prop(settings, "bounce_tolerance")
        box.prop(settings, "occluder_scope")
        box.prop(settings, "occluders")
        box.prop(settings, "bake_target")
        if settings.bake_target == 'TEXELS':
            col = box.column(align=True)
            obj = context.active_object
            if obj is not None and obj.type == 'MESH':
                col.prop_search(settings, "texel_uv", obj.data, "uv_layers")
            else:
                col.prop(settings, "texel_uv")
            row = col.row(align=True)
            row.prop(settings, "texel_width")
            row.prop(settings, "texel_height")
            col.prop(settings, "texel_samples")
            col.prop(settings, "texel_dilate")
            col.prop(settings, "texel_folder")
        box.prop(settings, "method")
        if settings.method in {'M1', 'M2', 'M3', 'M4'}:
            box.prop(settings, "quantizer")
        elif settings.method == 'AUTO':
            box.prop(settings, "budget")
        if settings.bounces and settings.method != 'FLOAT':
            box.prop(settings, "rgb_codec")
        box.prop(settings, "cluster")
        box.prop(settings, "apply_modifiers")
        box.prop(settings, "make_single_user")
        row = box.row(align=True)
        row.operator("shprt.bake", icon='RENDER_STILL')
        row.operator("shprt.clear", icon='X')

        box = layout.box()
        box.label(text="Preview and Export", icon='SHADING_RENDERED')
        box.prop(settings, "preview_mode")
        box.prop(settings, "assign_preview")
        box.operator("shprt.assign_preview", icon='MATERIAL')
        draw_shown(box, context.scene)
        box.prop(settings, "export_ao_colour")
        box.operator("shprt.export_gltf", icon='EXPORT')

        self.draw_object(layout, context.active_object)

    def draw_object(self, layout, obj):
        metadata, stale = bake_status(obj)
        box = layout.box()
        if metadata is None:
            box.label(text="Active object: not baked", icon='INFO')
            return
        box.label(text=f"{obj.name}: {len(obj.data.vertices):,} vertices", icon='MESH_DATA')
        col = box.column(align=True)
        # A bake from before the traversal setting recorded none: it was watertight.
        traversal = metadata.get("traversal", DEFAULT_TRAVERSAL)
        texels = metadata.get("target") == "texels"
        where = (f"texels {metadata['resolution'][0]} x {metadata['resolution'][1]} on '{metadata.get('uv_map')}'"
                 if texels else metadata.get('domain', '').lower())
        col.label(text=f"{metadata.get('bands')} bands, {metadata.get('rays')} rays, {metadata.get('sampler')}, "
                       f"{where}"
                       + ("" if traversal == DEFAULT_TRAVERSAL else f", {traversal} traversal")
                       + (", least squares" if metadata.get("fit") == "least-squares" else "")
                       + (", denoised" if metadata.get("denoise") else ""))
        element = "texel" if texels else "vertex"
        codec = metadata.get("codec")
        if codec:
            bits = sum(codec["bits"])
            col.label(text=f"{codec['method']}: {-(-bits // 8)} bytes per {element} ({bits} bits)")
            errors = metadata.get("errors", {})
            if errors:
                psnr = errors.get("coefficient_psnr")
                col.label(text=f"Coefficient PSNR {psnr:.1f} dB" if psnr is not None else "Exact")
                if errors.get("shaded_rms_percent") is not None:
                    col.label(text=f"Shaded RMS {errors['shaded_rms_percent']:.2f}%, "
                                   f"max {errors['shaded_max_percent']:.2f}%")
        else:
            col.label(text=f"Float: {4 * metadata.get('bands', 3) ** 2} bytes per {element}")
        surface = metadata.get("surface_error")          # bake --surface-error (docs/NOTES-surface.md)
        if surface:
            irradiance = surface.get("irradiance_rms_percent")
            col.label(text=f"Surface AO RMS {surface['ao_rms']:.4f}"
                           + (f", irradiance {irradiance:.1f}%" if irradiance is not None else "")
                           + f" ({surface['points']} points)")
        if metadata.get("fit") == "least-squares":
            if metadata.get("fit_choice", "least-squares") == "least-squares":
                col.label(text="Vertex values: least-squares fit over the triangles")
            else:
                col.label(text="Vertex values: traced (least squares did not pay on held-out samples)")
        share = metadata.get("negative_irradiance_share")
        if share:
            col.label(text=f"Negative irradiance at {100 * share:.1f}% of the elements (shown as 0): "
                           f"try a deringing window", icon='ERROR')
        elif share is not None:
            col.label(text="Irradiance non-negative everywhere under the bake's light")
        from ..preview.material import shows_preview
        if shows_preview(obj):
            col.label(text=f"The preview shows all {metadata.get('bands')} bands")
        if metadata.get("imported_from"):
            col.label(text=f"Imported from {metadata['imported_from']} {metadata.get('baked_at', '?')}")
        else:
            col.label(text=f"Baked {metadata.get('baked_at', '?')}")
        if stale:
            col.label(text=f"Stale: {stale}", icon='ERROR')
        elif obj.mode == 'EDIT':
            col.label(text=EDIT_MODE_STATUS, icon='INFO')


#: What the panel says of a baked object in Edit Mode, whose staleness cannot be checked there (bake_status).
EDIT_MODE_STATUS = "In Edit Mode: whether the bake is up to date is checked once you leave it"


classes = (SHPRT_PT_main,)

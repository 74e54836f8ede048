"""The sidebar panel draws: every property it shows exists, every operator it offers is registered,
for an unbaked and a baked active object (headless Blender cannot draw a real panel, so a
recording layout stands in for it)."""

import bpy
import pytest

from bake_scenes import bake, cube, grid

from shprt_addon.blender.ui.panel import SHPRT_PT_main
from shprt_addon.core.codec.compression import CompressionSettings

pytestmark = pytest.mark.blender


class RecordingLayout:
    """Accepts the UILayout calls the panel makes and checks their targets exist."""

    def __init__(self):
        self.props, self.operators, self.labels = [], [], []
        self.use_property_split = self.use_property_decorate = False

    def _child(self, *args, **kwargs):
        return self

    box = row = column = split = _child

    def prop(self, data, name, **kwargs):
        assert hasattr(data, name), f"the panel shows a missing property {name!r}"
        self.props.append(name)

    def prop_search(self, data, name, search_data, search_name, **kwargs):
        assert hasattr(data, name) and hasattr(search_data, search_name), f"prop_search of {name!r}"
        self.props.append(name)

    def operator(self, idname, **kwargs):
        category, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, category), name), f"the panel offers a missing operator {idname!r}"
        self.operators.append(idname)
        return type("Properties", (), {})()

    def operator_menu_enum(self, idname, prop, **kwargs):
        self.operator(idname)

    def label(self, text="", **kwargs):
        self.labels.append(text)

    def template_list(self, list_type, list_id, data, prop, active_data, active_prop, **kwargs):
        assert hasattr(bpy.types, list_type), f"the panel shows a missing UIList {list_type!r}"
        assert hasattr(data, prop) and hasattr(active_data, active_prop)
        self.props.append(prop)

    def separator(self, **kwargs):
        pass


class StandInPanel:
    """The panel's draw functions, run on a recording layout (bpy panels cannot be made headless)."""

    draw = SHPRT_PT_main.draw
    draw_object = SHPRT_PT_main.draw_object

    def __init__(self, layout):
        self.layout = layout


def draw(context):
    layout = RecordingLayout()
    StandInPanel(layout).draw(context)
    return layout


def test_panel_draws_for_unbaked_and_baked_objects(scene):
    ground = grid(scene, segments=4)
    block = cube(scene, size=0.5, location=(0, 0, 0.5))
    bpy.context.view_layer.objects.active = ground
    layout = draw(bpy.context)
    assert {"shprt.bake", "shprt.project_world", "shprt.export_gltf", "shprt.apply_preset"} <= set(layout.operators)
    assert "cluster" in layout.props, "the Bake box offers the Cluster setting"
    assert "Active object: not baked" in layout.labels
    bake([ground, block], rays=16, compression=CompressionSettings("M2"))
    layout = draw(bpy.context)
    assert any("bytes per vertex" in text for text in layout.labels)
    assert not any(text.startswith("Stale") for text in layout.labels)
    for method in ('M1', 'AUTO', 'FLOAT'):
        scene.shprt.method = method
        draw(bpy.context)


def test_panel_shows_the_surface_error_and_the_fit_of_a_bake_that_measured_them(scene):
    """A bake with a surface error and the least-squares fit: the panel says both (from the mesh's metadata)."""
    from shprt_addon.core.bake.fit_bake import FitSettings
    from shprt_addon.core.bake.surface_error import SurfaceErrorSettings
    ground = grid(scene, segments=4)
    cube(scene, size=0.5, location=(0, 0, 0.5))
    bpy.context.view_layer.objects.active = ground
    bake([ground], rays=16, surface_error=SurfaceErrorSettings(50, 64), fit=FitSettings("least-squares"))
    assert ground.data["shprt"]["surface_error"]["points"] == 50
    labels = draw(bpy.context).labels
    assert any(text.startswith("Surface AO RMS") and "(50 points)" in text for text in labels), labels
    kept = {"least-squares": "Vertex values: least-squares fit over the triangles",
            "point": "Vertex values: traced (least squares did not pay on held-out samples)"}
    assert kept[ground.data["shprt"]["fit_choice"]] in labels, labels


def test_panel_says_when_least_squares_kept_the_traced_values(scene):
    """A lone open plane is exact at any rays: the held-out choice keeps the traced values, and the panel says so."""
    from shprt_addon.core.bake.fit_bake import FitSettings
    ground = grid(scene, segments=4)
    bpy.context.view_layer.objects.active = ground
    bake([ground], rays=16, fit=FitSettings("least-squares"))
    assert ground.data["shprt"]["fit_choice"] == "point"
    assert "Vertex values: traced (least squares did not pay on held-out samples)" in draw(bpy.context).labels


def test_panel_draws_the_texel_settings_for_bake_into_texels(scene):
    ground = grid(scene, segments=4)
    bpy.context.view_layer.objects.active = ground
    assert "texel_width" not in draw(bpy.context).props
    scene.shprt.bake_target = 'TEXELS'
    props = draw(bpy.context).props
    assert {"bake_target", "texel_uv", "texel_width", "texel_height", "texel_samples", "texel_dilate",
            "texel_folder"} <= set(props)


def test_panel_draws_when_a_meshs_shprt_property_is_not_a_bake(scene):
    """A custom property 'shprt' set by hand to a string is not a bake: the panel says 'not baked' (it raised)."""
    ground = grid(scene, segments=2)
    ground.data["shprt"] = "notes"
    bpy.context.view_layer.objects.active = ground
    labels = draw(bpy.context).labels
    assert "Active object: not baked" in labels and "No object shows the bake" in labels


@pytest.mark.parametrize("target", ['VERTICES', 'TEXELS'])
def test_a_fresh_bake_is_not_called_stale_in_edit_mode(scene, target):
    """In Edit Mode the evaluated mesh holds none of the mesh's arrays, so the check said 'Stale: it was
    edited or moved after the bake' of a bake just made (vertex or texel) as soon as Edit Mode was entered.
    The panel says the check waits for Object Mode instead, and checks again there."""
    from shprt_addon.blender.ui.panel import EDIT_MODE_STATUS
    from texel_scenes import panel_baked_plate
    plate = panel_baked_plate(scene, target)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.context.view_layer.update()
    labels = draw(bpy.context).labels
    assert not any(text.startswith("Stale") for text in labels), labels
    assert EDIT_MODE_STATUS in labels
    bpy.ops.object.mode_set(mode='OBJECT')
    plate.location.x += 1.0
    bpy.context.view_layer.update()
    labels = draw(bpy.context).labels
    assert any(text.startswith("Stale: it was edited or moved") for text in labels), labels
    assert EDIT_MODE_STATUS not in labels

"""Staleness of a baked group: a bake is stale when anything that cast shadows on it, or its light, changed.

A ground and Suzanne baked together: moving Suzanne changes the ground's shadows, so both read stale in the
panel and both are left out of a glTF export with a warning; a new stored light makes them stale too; an
unchanged scene (also saved and reopened) stays fresh.
"""

import bpy
import numpy as np
import pytest

from bake_scenes import bake, cube, grid, save_blend
from gltf_files import Glb, export_gltf
from shprt_addon.blender.preview import live
from shprt_addon.blender.scene.light_store import store_light
from shprt_addon.blender.scene.staleness import stale_reason
from shprt_addon.blender.ui.panel import bake_status

pytestmark = pytest.mark.blender

#: A constant white light, 3 bands (only its identity matters here).
WHITE = np.zeros((9, 3))
WHITE[0] = 3.5449077


def _ground_and_suzanne(scene):
    ground = grid(scene, "ground", segments=8, size=4.0)
    bpy.ops.mesh.primitive_monkey_add(size=1.0, location=(0.0, 0.0, 0.6))
    suzanne = bpy.context.active_object
    suzanne.name = "Suzanne"
    store_light(scene, WHITE, "white")
    bake([ground, suzanne], rays=16)
    return ground, suzanne


def _reasons(*objects):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return {obj.name: stale_reason(obj, obj.data["shprt"].to_dict(), depsgraph) for obj in objects}


def _panel_stale_line(obj):
    """What the panel's per-object box says of staleness (its cache follows depsgraph updates)."""
    bpy.context.view_layer.update()
    _, stale = bake_status(obj)
    return stale


def test_an_unchanged_group_stays_fresh_also_after_reopening(scene, tmp_path):
    """Right after the bake, and after saving and reopening the file, neither object reads stale; the metadata
    holds the group's hashes and the names of the group."""
    ground, suzanne = _ground_and_suzanne(scene)
    assert _reasons(ground, suzanne) == {"ground": "", "Suzanne": ""}
    metadata = ground.data["shprt"].to_dict()
    assert metadata["group_hash"] == suzanne.data["shprt"]["group_hash"]
    assert metadata["inputs_hash"] == suzanne.data["shprt"]["inputs_hash"]
    assert metadata["occluders"] == {"scope": "scene", "collection": "", "group": ["ground", "Suzanne"]}
    path = save_blend(tmp_path / "baked.blend")
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    assert _reasons(bpy.data.objects["ground"], bpy.data.objects["Suzanne"]) == {"ground": "", "Suzanne": ""}


def test_moving_one_object_makes_the_whole_group_stale_in_the_panel(scene):
    """Suzanne moved 3 m: the panel's stale line shows for Suzanne (it moved) and for the ground (its shadow
    moved away); moved back exactly, both are fresh again."""
    ground, suzanne = _ground_and_suzanne(scene)
    assert _panel_stale_line(ground) == "" and _panel_stale_line(suzanne) == ""
    suzanne.location.x += 3.0
    assert _panel_stale_line(suzanne).startswith("it was edited or moved")
    assert _panel_stale_line(ground).startswith("something that casts shadows on it changed")
    suzanne.location.x -= 3.0
    assert _panel_stale_line(ground) == "" and _panel_stale_line(suzanne) == ""


def test_moving_one_object_leaves_both_out_of_the_gltf_export(scene, gltf_hooks, tmp_path, capfd):
    """The glTF export after the move writes neither mesh's PRT data and warns for each."""
    _ground_and_suzanne(scene)
    bpy.data.objects["Suzanne"].location.x += 3.0
    capfd.readouterr()
    export_gltf(tmp_path / "moved.glb")
    text = "".join(capfd.readouterr())
    glb = Glb(tmp_path / "moved.glb")
    for name in ("ground", "Suzanne"):
        assert f"shprt: mesh '{name}' exported without PRT data" in text, text[-3000:]
        assert not [a for a in glb.primitive(name)["attributes"] if a.startswith("_SHPRT")]


def test_a_new_object_in_the_scene_or_a_changed_light_makes_it_stale(scene):
    """A cube appearing near the group casts shadows on it (stale); a cube baked with the group's occluders
    only is not affected by it. A new stored light makes the scene-wide bake stale with 'the light changed'."""
    alone = cube(scene, "alone", location=(10, 0, 0.5))        # there before the group's bake: one of its casters
    ground, suzanne = _ground_and_suzanne(scene)
    bake([alone], rays=16, occluder_scope="group")
    cube(scene, "newcomer", location=(1.5, 0, 0.5))
    reasons = _reasons(ground, suzanne, alone)
    assert reasons["ground"].startswith("something that casts shadows on it changed")
    assert reasons["Suzanne"].startswith("something that casts shadows on it changed")
    assert reasons["alone"] == ""
    bpy.data.objects.remove(bpy.data.objects["newcomer"])
    assert _reasons(ground, suzanne) == {"ground": "", "Suzanne": ""}
    store_light(scene, 2 * WHITE, "brighter")
    assert _panel_stale_line(ground).startswith("the light changed")
    assert _reasons(suzanne)["Suzanne"].startswith("the light changed")


def test_hiding_an_occluder_from_renders_makes_it_stale(scene):
    """A cube that shadowed the ground, hidden from renders afterwards, no longer casts: the ground is stale."""
    ground = grid(scene, "ground", segments=4, size=2.0)
    box = cube(scene, "box", size=0.5, location=(0, 0, 0.5))
    bake([ground], rays=16)
    assert _reasons(ground)["ground"] == ""
    box.hide_render = True
    assert _reasons(ground)["ground"].startswith("something that casts shadows on it changed")


def test_apply_modifiers_and_single_user_bakes_are_fresh(scene):
    """A bake that applied modifiers (its mesh replaced by the evaluated one) or made a mesh single-user reads
    fresh right after: the inputs were hashed from the same evaluated meshes the objects then have."""
    ground = grid(scene, "ground", segments=4, size=2.0)
    ground.modifiers.new("subdivide", 'SUBSURF').levels = 1
    twin = bpy.data.objects.new("twin", ground.data)
    scene.collection.objects.link(twin)
    twin.location.x = 3.0
    bake([ground, twin], rays=8, apply_modifiers=True, make_single_user=True)
    assert not ground.modifiers and ground.data != twin.data
    assert _reasons(ground, twin) == {"ground": "", "twin": ""}


def test_the_check_is_cached_until_the_next_depsgraph_update(scene, monkeypatch):
    """The panel asks the check once per depsgraph update, not once per draw."""
    ground, _ = _ground_and_suzanne(scene)
    bpy.context.view_layer.update()
    live._stale_cache.clear()
    calls = []
    import shprt_addon.blender.scene.staleness as staleness
    original = staleness.stale_reason
    monkeypatch.setattr(staleness, "stale_reason", lambda *args: calls.append(1) or original(*args))
    for _ in range(3):
        bake_status(ground)
    assert len(calls) == 1


def _edit(obj, change):
    if change == "move":
        obj.location.z += 0.25
    elif change == "edit a vertex":
        obj.data.vertices[3].co.x += 0.01
    elif change == "shade smooth":
        obj.data.shade_smooth()
    elif change == "mark an edge sharp":
        obj.data.shade_smooth()
        obj.data.edges[0].use_edge_sharp = True
    elif change == "displace modifier strength":
        obj.modifiers["push"].strength = 0.3
    elif change == "rename":
        obj.name = "renamed"


@pytest.mark.parametrize("change", ["nothing", "move", "edit a vertex", "shade smooth", "mark an edge sharp",
                                    "displace modifier strength", "rename"])
def test_the_cheap_check_agrees_with_the_full_geometry_hash(scene, change):
    """The check's digest of an object's own inputs (raw evaluated arrays and matrix) changes exactly when the
    slow reference - the geometry hash of its sample points, read and sampled as a bake does - changes."""
    from shprt_addon.blender.scene.bake_inputs import gather_targets
    from shprt_addon.blender.scene.staleness import object_inputs_hash
    from shprt_addon.core.bake.staleness import geometry_hash
    box = cube(scene, "box", size=1.0)
    box.data.shade_flat()
    box.modifiers.new("push", 'DISPLACE').strength = 0.1

    def both():
        depsgraph = bpy.context.evaluated_depsgraph_get()
        samples = gather_targets([box], depsgraph)[0].samples
        return object_inputs_hash(box, depsgraph), geometry_hash(samples.positions, samples.normals)

    before = both()
    _edit(box, change)
    bpy.context.view_layer.update()
    after = both()
    cheap_changed, full_changed = before[0] != after[0], before[1] != after[1]
    assert cheap_changed == full_changed
    assert full_changed == (change not in ("nothing", "rename"))

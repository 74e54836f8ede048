"""What casts shadows on a bake: by default every visible object that renders, as Cycles shows it.

Known answers: a grid with nothing rendering above it is unoccluded, so every vertex
gets exactly A_l Y_lm(+Z) (to float32 rounding); under an object 0.3-0.5 above it, the
nearest vertex loses far more than a Monte Carlo tolerance of its sky. The selection
(or ``--objects``) chooses only what is baked; ``--occluders group`` keeps the shadows
to the baked group.
"""

import bmesh
import bpy
import numpy as np
import pytest

from bake_scenes import (T0_OPEN, bake, cube, expected_open_transfer, grid, read_json, run_cli, save_blend,
                         transfer_of, vertex_positions_world)

pytestmark = pytest.mark.blender

#: One float32 ulp at 1: an unoccluded vertex's stored transfer is the float32 rounding of the exact answer.
FLOAT32_ATOL = float(np.finfo(np.float32).eps)

#: Under each caster the darkest nearby vertex keeps less than this share of an open vertex's T0: each caster
#: is at least 0.6 wide and at most 0.5 above the grid, so it hides well over a third of the cosine-weighted
#: sky, far beyond the 64-ray noise (0.5 / sqrt(64) = 0.06).
SHADOWED_SHARE = 0.8

#: Where each caster stands over the ground (x of its centre); the ground spans -3.5 .. 3.5.
CASTER_X = {"cone": -2.2, "curve": 0.0, "text": 2.2}


def _cone_instance(scene):
    """An empty instancing a collection (linked to no scene) that holds a cone of radius 0.4 at z 0.5."""
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, segments=16, radius1=0.4, radius2=0.0, depth=0.6)
    mesh = bpy.data.meshes.new("cone")
    bm.to_mesh(mesh)
    bm.free()
    source = bpy.data.collections.new("Props")
    source.objects.link(bpy.data.objects.new("cone", mesh))
    instancer = bpy.data.objects.new("cone_instance", None)
    instancer.instance_type = 'COLLECTION'
    instancer.instance_collection = source
    instancer.location = (CASTER_X["cone"], 0.0, 0.5)
    scene.collection.objects.link(instancer)
    return instancer


def _tube_curve(scene):
    """A bevelled poly curve (a tube of radius 0.15, 1.2 long along y) at z 0.35."""
    data = bpy.data.curves.new("tube", 'CURVE')
    data.dimensions = '3D'
    data.bevel_depth = 0.15
    spline = data.splines.new('POLY')
    spline.points.add(1)
    spline.points[0].co = (0.0, -0.6, 0.0, 1.0)
    spline.points[1].co = (0.0, 0.6, 0.0, 1.0)
    obj = bpy.data.objects.new("tube", data)
    obj.location = (CASTER_X["curve"], 0.0, 0.35)
    scene.collection.objects.link(obj)
    return obj


def _text(scene):
    data = bpy.data.curves.new("label", 'FONT')
    data.body = "HH"
    obj = bpy.data.objects.new("label", data)
    obj.location = (CASTER_X["text"] - 0.6, -0.35, 0.25)
    scene.collection.objects.link(obj)
    return obj


def _casters_scene(scene):
    ground = grid(scene, "ground", segments=28, size=7.0)
    return ground, {"cone": _cone_instance(scene), "curve": _tube_curve(scene), "text": _text(scene)}


def _darkest_under(ground, x, t0):
    """T0 of the darkest ground vertex within 0.5 of (x, 0)."""
    positions = vertex_positions_world(ground)
    near = np.hypot(positions[:, 0] - x, positions[:, 1]) <= 0.5
    assert near.any()
    return float(t0[near].min())


def _assert_unoccluded(mesh, vertices):
    np.testing.assert_allclose(transfer_of(mesh), np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], (vertices, 9)),
                               rtol=0, atol=FLOAT32_ATOL)


def test_instance_curve_and_text_shadow_the_ground_by_default_cli(scene, tmp_path):
    """``bake --objects ground``: a collection instance (an empty instancing a cone), a bevelled curve and a text
    object, none of them baked nor named, each darken the ground under it; the report's ``occluders`` counts
    them by kind. With ``--occluders group`` the ground is exactly unoccluded and only it is counted."""
    ground, _ = _casters_scene(scene)
    blend = save_blend(tmp_path / "casters.blend")
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    done = run_cli("bake", blend, "--objects", "ground", "--rays", 64, "--save", out, "--report", report)
    assert done.returncode == 0, done
    occluders = read_json(report)["occluders"]
    assert occluders["scope"] == "scene" and occluders["collection"] is None
    assert occluders["objects"] == 3                    # ground, curve, text (the empty has no geometry)
    assert occluders["instances"] == 1                  # the cone, through the empty
    assert occluders["by_type"] == {"CURVE": 1, "FONT": 1, "MESH": 2}
    assert occluders["triangles"] > 2 * 28 * 28 + 16    # the ground, the cone and the tube and letters
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    ground = bpy.data.objects["ground"]
    t0 = transfer_of(ground.data)[:, 0]
    for kind, x in CASTER_X.items():
        assert _darkest_under(ground, x, t0) < SHADOWED_SHARE * T0_OPEN, kind
    far = np.abs(vertex_positions_world(ground)[:, 1]) >= 3.0   # the grid's far edges see open sky
    assert np.abs(t0[far] - T0_OPEN).max() < 0.1 * T0_OPEN

    out_group, report_group = tmp_path / "group.blend", tmp_path / "group.json"
    done = run_cli("bake", blend, "--objects", "ground", "--occluders", "group", "--rays", 64,
                   "--save", out_group, "--report", report_group)
    assert done.returncode == 0, done
    occluders = read_json(report_group)["occluders"]
    assert occluders["scope"] == "group"
    assert (occluders["objects"], occluders["instances"], occluders["by_type"]) == (1, 0, {"MESH": 1})
    assert occluders["triangles"] == 2 * 28 * 28
    bpy.ops.wm.open_mainfile(filepath=str(out_group), load_ui=False)
    _assert_unoccluded(bpy.data.objects["ground"].data, 29 * 29)


def test_cli_occluders_group_with_a_collection_and_unknown_names(scene, tmp_path):
    """``--occluders group,Extra`` casts the group's and Extra's shadows only (a cube in Extra; a text elsewhere
    casts none): bit-identical to an in-process bake with the text deleted; with the scene's occluders the text
    does cast. An unknown collection is refused with a one-line error naming it."""
    ground = grid(scene, "ground", segments=16, size=4.0)
    box = cube(scene, "box", size=0.8, location=(-1.0, 0.0, 0.6))
    scene.collection.objects.unlink(box)
    extra = bpy.data.collections.new("Extra")
    scene.collection.children.link(extra)
    extra.objects.link(box)
    _text(scene).location = (1.0, -0.35, 0.25)
    blend = save_blend(tmp_path / "extra.blend")
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    done = run_cli("bake", blend, "--objects", "ground", "--occluders", "group,Extra", "--rays", 64,
                   "--save", out, "--report", report)
    assert done.returncode == 0, done
    assert read_json(report)["occluders"]["by_type"] == {"MESH": 2}
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    ground = bpy.data.objects["ground"]
    cli_transfer = transfer_of(ground.data).copy()
    assert _darkest_under(ground, -1.0, cli_transfer[:, 0]) < SHADOWED_SHARE * T0_OPEN
    bake([ground], rays=64)                                              # the scene: the text shadows too
    assert _darkest_under(ground, 1.6, transfer_of(ground.data)[:, 0]) < _darkest_under(ground, 1.6, cli_transfer[:, 0])
    bpy.data.objects.remove(bpy.data.objects["label"])
    bake([ground], rays=64, occluders=bpy.data.collections["Extra"], occluder_scope="group")
    assert np.array_equal(transfer_of(ground.data), cli_transfer)
    bad = run_cli("bake", blend, "--objects", "ground", "--occluders", "Nowhere", "--rays", 4,
                  "--report", tmp_path / "bad.json")
    assert bad.returncode == 2 and bad.errors == ["shprt: error: occluder collection 'Nowhere' not found"], bad
    assert not (tmp_path / "bad.json").exists()


@pytest.mark.parametrize("how", ["hide_render", "hidden_in_view_layer", "hidden_in_viewport", "no_shadow_ray",
                                 "collection_disabled_in_renders"])
def test_a_hidden_object_casts_no_shadow(scene, how):
    """A cube that Cycles would not render (or whose shadow-ray visibility is off) casts no shadow: the grid
    under it is exactly unoccluded; shown again, the same cube darkens it."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    box = cube(scene, "box", size=0.8, location=(0.0, 0.0, 0.6))
    if how == "collection_disabled_in_renders":
        scene.collection.objects.unlink(box)
        hidden = bpy.data.collections.new("Hidden")
        scene.collection.children.link(hidden)
        hidden.objects.link(box)
        hidden.hide_render = True
    elif how == "hide_render":
        box.hide_render = True
    elif how == "hidden_in_view_layer":
        box.hide_set(True)
    elif how == "hidden_in_viewport":
        box.hide_viewport = True
    else:
        box.visible_shadow = False
    bpy.context.view_layer.update()
    bake([ground], rays=64)
    _assert_unoccluded(ground.data, 81)
    box.hide_render = box.hide_viewport = False
    box.hide_set(False)
    box.visible_shadow = True
    for child in scene.collection.children:
        child.hide_render = False
    bpy.context.view_layer.update()
    bake([ground], rays=64)
    assert transfer_of(ground.data)[:, 0].min() < SHADOWED_SHARE * T0_OPEN


def test_bake_operator_uses_the_scene_or_the_group(scene):
    """bpy.ops.shprt.bake with only the ground selected: the curve above it shadows it with the panel's
    'Scene' setting and not with 'Group Only'; the curve itself is never baked."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    tube = _tube_curve(scene)
    scene.shprt.rays = 64
    for obj in scene.objects:
        obj.select_set(obj == ground)
    bpy.context.view_layer.objects.active = ground
    assert scene.shprt.occluder_scope == 'SCENE'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert transfer_of(ground.data)[:, 0].min() < SHADOWED_SHARE * T0_OPEN
    scene.shprt.occluder_scope = 'GROUP'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    _assert_unoccluded(ground.data, 81)
    assert "shprt" not in tube.data


def test_bake_operator_says_what_became_of_a_selected_curve(scene, capfd):
    """A curve selected with the ground is not baked (only meshes hold attributes): the operator's warning says
    so, and that with 'Group Only' it casts no shadow."""
    ground = grid(scene, "ground", segments=4, size=2.0)
    tube = _tube_curve(scene)
    scene.shprt.rays, scene.shprt.occluder_scope = 8, 'GROUP'
    for obj in (ground, tube):
        obj.select_set(True)
    bpy.context.view_layer.objects.active = ground
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    text = "".join(capfd.readouterr())
    assert "1 selected object(s) that are not meshes are not baked ('tube')" in text, text[-2000:]
    assert "cast no shadow" in text
    _assert_unoccluded(ground.data, 25)


def test_baked_objects_shadow_each_other_bit_identically_in_either_scope(scene):
    """When every visible object is baked, 'scene' and 'group' see the same triangles in the same order, so the
    bakes are bit-identical (the default changed nothing for a scene baked whole)."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    box = cube(scene, "box", size=0.6, location=(0.0, 0.0, 0.5))
    bake([ground, box], rays=64, occluder_scope="group")
    group = (transfer_of(ground.data).copy(), transfer_of(box.data).copy())
    result = bake([ground, box], rays=64)
    assert np.array_equal(transfer_of(ground.data), group[0]) and np.array_equal(transfer_of(box.data), group[1])
    assert result.occluders["objects"] == 2 and result.occluders["instances"] == 0


def test_an_unknown_scope_is_refused(scene):
    from shprt_addon.blender.scene.bake_inputs import BakeInputError
    ground = grid(scene, "ground", segments=2)
    with pytest.raises(BakeInputError, match="occluders must be one of scene, group"):
        bake([ground], occluder_scope="everything")
    assert "shprt" not in ground.data

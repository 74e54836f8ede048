"""Modifiers: a bake sees the evaluated (modified) mesh; topology changes are refused or applied."""

import bpy
import numpy as np
import pytest

from shprt_addon.blender.scene.bake_inputs import BakeInputError
from bake_scenes import (T0_OPEN, bake, collection, expected_open_transfer, grid, read_json, run_cli, save_blend,
                         snapshot, transfer_of)

pytestmark = pytest.mark.blender

#: One float32 ulp at 1: stored values are float32 roundings of exact float64 answers.
FLOAT32_ATOL = float(np.finfo(np.float32).eps)


def _under_a_ceiling(scene):
    """A small grid at z = 0 under a wide ceiling at z = 1 that only casts shadows."""
    plate = grid(scene, "plate", segments=6, size=1.0)
    ceiling = grid(scene, "ceiling", segments=1, size=40.0, location=(0, 0, 1))
    scene.collection.objects.unlink(ceiling)
    return plate, collection(scene, "Occluders", [ceiling])


def _displace_up(obj, distance):
    modifier = obj.modifiers.new("Displace", 'DISPLACE')
    modifier.direction = 'Z'
    modifier.mid_level = 0.0          # no texture: the displacement is (1 - mid_level) * strength
    modifier.strength = distance
    bpy.context.view_layer.update()
    return modifier


def test_displace_modifier_moves_the_baked_points(scene):
    """A topology-preserving modifier is baked as evaluated: a plate under a ceiling is almost black, and
    displaced by 2 up through the ceiling it sees the open sky (T = A_l Y_lm(+Z) exactly), while its
    mesh and modifier stay as they were (nothing is applied)."""
    plate, occluders = _under_a_ceiling(scene)
    bake([plate], rays=128, occluders=occluders)
    assert transfer_of(plate.data)[:, 0].max() < 0.1 * T0_OPEN, "under the ceiling the plate is dark"
    _displace_up(plate, 2.0)
    coordinates = snapshot(plate.data)["attributes"]["position"]
    bake([plate], rays=128, occluders=occluders)
    stored = transfer_of(plate.data)
    assert stored.shape == (49, 9) and plate.data["shprt"]["domain"] == 'POINT'
    np.testing.assert_allclose(stored, np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], stored.shape),
                               rtol=0, atol=FLOAT32_ATOL)
    assert [m.type for m in plate.modifiers] == ['DISPLACE']
    assert snapshot(plate.data)["attributes"]["position"] == coordinates


def _subdivided(scene, name="subdivided"):
    obj = grid(scene, name, segments=3, size=1.0)
    obj.modifiers.new("Subdivision", 'SUBSURF').levels = 1
    bpy.context.view_layer.update()
    return obj


def test_topology_changing_modifier_is_refused_in_process(scene):
    """bake_objects refuses a Subdivision modifier with a one-line BakeInputError naming the object and the
    modifier and pointing to --apply-modifiers, and writes nothing."""
    obj = _subdivided(scene)
    before = snapshot(obj.data)
    with pytest.raises(BakeInputError) as caught:
        bake([obj])
    message = str(caught.value)
    assert "\n" not in message
    assert "'subdivided'" in message and "Subdivision" in message and "apply" in message.lower()
    assert snapshot(obj.data) == before


def test_topology_changing_modifier_cli_refuses_then_applies(scene, tmp_path):
    """The CLI refuses a Subdivision modifier (exit 2, one 'shprt: error:' line naming the object, no output
    files); with --apply-modifiers it bakes the subdivided mesh (16 -> 49 vertices, modifier gone) and
    the flat, lone grid gets T = A_l Y_lm(+Z) exactly."""
    _subdivided(scene)
    blend = save_blend(tmp_path / "in.blend")
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    refused = run_cli("bake", blend, "--rays", 32, "--save", out, "--report", report)
    assert refused.returncode == 2, refused
    assert len(refused.errors) == 1 and len(refused.shprt_lines) == 1, refused
    assert "'subdivided'" in refused.errors[0] and "--apply-modifiers" in refused.errors[0]
    assert not out.exists() and not report.exists()
    applied = run_cli("bake", blend, "--rays", 32, "--apply-modifiers", "--save", out, "--report", report)
    assert applied.returncode == 0, applied
    assert not applied.errors
    assert read_json(report)["objects"][0]["vertices"] == 49
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    obj = bpy.data.objects["subdivided"]
    assert len(obj.data.vertices) == 49 and len(obj.modifiers) == 0
    assert obj.data.name == "subdivided", "the applied mesh takes the old, now unused, mesh's name"
    stored = transfer_of(obj.data)
    assert stored.shape == (49, 9)
    np.testing.assert_allclose(stored, np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], stored.shape),
                               rtol=0, atol=FLOAT32_ATOL)


def test_a_reordering_modifier_with_the_same_counts_is_refused(scene):
    """A Geometry Nodes 'Sort Elements' keeps the counts but renumbers vertices: writing the
    evaluated order onto the original mesh would put transfers on the wrong vertices."""
    import bpy
    from shprt_addon.blender.scene.bake_inputs import BakeInputError, gather_targets

    bpy.ops.mesh.primitive_grid_add(x_subdivisions=3, y_subdivisions=3)
    grid = bpy.context.object
    tree = bpy.data.node_groups.new("Reverse", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    group_in, group_out = tree.nodes.new('NodeGroupInput'), tree.nodes.new('NodeGroupOutput')
    sort = tree.nodes.new('GeometryNodeSortElements')
    index = tree.nodes.new('GeometryNodeInputIndex')
    negate = tree.nodes.new('ShaderNodeMath')
    negate.operation = 'MULTIPLY'
    negate.inputs[1].default_value = -1.0
    tree.links.new(index.outputs[0], negate.inputs[0])
    tree.links.new(negate.outputs[0], sort.inputs["Sort Weight"])
    tree.links.new(group_in.outputs[0], sort.inputs["Geometry"])
    tree.links.new(sort.outputs[0], group_out.inputs[0])
    grid.modifiers.new("Reverse", 'NODES').node_group = tree
    with pytest.raises(BakeInputError, match="'Grid'.*Reverse"):
        gather_targets([grid], bpy.context.evaluated_depsgraph_get())

"""Objects in states a bake must not write into blindly: linked from a library, with shape keys, in Edit Mode.

- Linked from a library: attributes written into a linked mesh vanish on save, so the bake refuses with a
  message naming the library (the user makes it local); a linked object still casts shadows.
- ``--apply-modifiers`` on a mesh with shape keys: Blender's own Apply refuses ("Modifier cannot be applied
  to a mesh with shape keys"), and so does the bake, keeping keys and modifiers.
- Edit Mode: bpy.ops.shprt.bake leaves it first (as Blender's bake does, so the edits are baked and the
  attributes are not overwritten by the edit copy) and returns to it; bake_objects refuses it.
"""

import bmesh
import bpy
import pytest

from bake_scenes import (T0_OPEN, bake, cube, grid, read_json, run_cli, save_blend, snapshot, transfer_of,
                         vertex_positions_world)
from shprt_addon.blender.scene.bake_inputs import BakeInputError

pytestmark = pytest.mark.blender

#: Under a 1 m cube resting 0.1 m above the grid, its centre vertex keeps far less than this share of an open
#: vertex's sky (the cube's bottom covers about 0.9 of it), beyond any 64-ray noise.
SHADOWED_SHARE = 0.5


def _library_with_a_cube(tmp_path):
    """A library .blend holding the object 'shelf' (a cube) and its mesh; returns its path."""
    shelf = cube(None, "shelf", size=1.0, location=(0, 0, 0.6))
    path = str(tmp_path / "props_library.blend")
    bpy.data.libraries.write(path, {shelf, shelf.data})
    bpy.data.objects.remove(shelf)
    return path


def _link(path, name):
    with bpy.data.libraries.load(path, link=True) as (source, target):
        target.objects = [name]
    obj = target.objects[0]
    bpy.context.scene.collection.objects.link(obj)
    return obj


def test_baking_a_linked_object_is_refused_naming_the_library(scene, tmp_path):
    """In process and through the CLI: the linked 'shelf' is refused with one line naming the library file,
    nothing is written (its mesh, the ground); baking only the local ground works, and the linked shelf
    shadows it."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    shelf = _link(_library_with_a_cube(tmp_path), "shelf")
    assert shelf.library is not None and shelf.data.library is not None
    before = snapshot(ground.data), snapshot(shelf.data)
    with pytest.raises(BakeInputError, match=r"'shelf'.*linked from library 'props_library.blend'.*vanish on save"):
        bake([ground, shelf])
    assert (snapshot(ground.data), snapshot(shelf.data)) == before
    blend = save_blend(tmp_path / "uses_library.blend")
    refused = run_cli("bake", blend, "--objects", "ground,shelf", "--rays", 8, "--save", tmp_path / "out.blend")
    assert refused.returncode == 2 and len(refused.errors) == 1, refused
    assert "props_library.blend" in refused.errors[0] and "'shelf'" in refused.errors[0]
    assert not (tmp_path / "out.blend").exists()
    bake([ground], rays=64)
    positions = vertex_positions_world(ground)
    centre = int(((positions[:, :2]) ** 2).sum(axis=1).argmin())
    assert transfer_of(ground.data)[centre, 0] < SHADOWED_SHARE * T0_OPEN


def test_without_objects_a_linked_object_is_left_out_with_a_note_and_still_shadows(scene, tmp_path):
    """The CLI's default set (no --objects) leaves the linked 'shelf' out with a note naming it, instead of
    refusing the whole bake; the ground is baked, and the shelf still shadows it."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    _link(_library_with_a_cube(tmp_path), "shelf")
    blend = save_blend(tmp_path / "uses_library.blend")
    result = run_cli("bake", blend, "--rays", 64, "--save", tmp_path / "out.blend", "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    report = read_json(tmp_path / "r.json")
    assert [o["name"] for o in report["objects"]] == ["ground"]
    assert any("linked from a library" in n and "'shelf'" in n for n in report["notes"]), report["notes"]
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "out.blend"))
    baked = bpy.data.objects["ground"]
    positions = vertex_positions_world(baked)
    centre = int(((positions[:, :2]) ** 2).sum(axis=1).argmin())
    assert transfer_of(baked.data)[centre, 0] < SHADOWED_SHARE * T0_OPEN
    del ground


def _keyed_and_subdivided(scene):
    box = cube(scene, "keyed", size=1.0)
    box.shape_key_add(name="Basis")
    raised = box.shape_key_add(name="Raised")
    raised.data[0].co.z += 0.3
    box.modifiers.new("subdivide", 'SUBSURF').levels = 1
    return box


def test_apply_modifiers_refuses_a_mesh_with_shape_keys(scene, tmp_path):
    """bake_objects(apply_modifiers=True) and ``bake --apply-modifiers`` refuse a subdivided mesh with shape
    keys as Blender's Apply does; the keys, the modifier and the mesh stay as they were."""
    box = _keyed_and_subdivided(scene)
    before = snapshot(box.data)
    with pytest.raises(BakeInputError, match=r"'keyed': Modifier cannot be applied to a mesh with shape keys"):
        bake([box], apply_modifiers=True)
    assert [k.name for k in box.data.shape_keys.key_blocks] == ["Basis", "Raised"]
    assert [m.name for m in box.modifiers] == ["subdivide"] and snapshot(box.data) == before
    blend = save_blend(tmp_path / "keyed.blend")
    refused = run_cli("bake", blend, "--apply-modifiers", "--rays", 8, "--save", tmp_path / "out.blend")
    assert refused.returncode == 2, refused
    assert refused.errors == [refused.errors[0]] and "Modifier cannot be applied to a mesh with shape keys" \
        in refused.errors[0]
    assert not (tmp_path / "out.blend").exists()


def test_shape_keys_without_a_topology_change_bake_the_shaped_mesh_and_keep_the_keys(scene):
    """Without a topology-changing modifier nothing is applied: the bake traces the evaluated (shaped) mesh and
    the keys stay."""
    box = cube(scene, "keyed", size=1.0)
    box.shape_key_add(name="Basis")
    box.shape_key_add(name="Raised").data[0].co.z += 0.3
    bake([box], rays=8, apply_modifiers=True)
    assert [k.name for k in box.data.shape_keys.key_blocks] == ["Basis", "Raised"]
    assert "SHPRT_T0" in box.data.attributes


def _enter_edit_mode(obj):
    for other in bpy.context.scene.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')


def test_bake_operator_in_edit_mode_leaves_it_bakes_the_edits_and_returns(scene):
    """bpy.ops.shprt.bake on a mesh in Edit Mode with an edit not yet left: the operator finishes, the
    object is back in Edit Mode, and after leaving it the attributes are there (one value per corner
    of the edited mesh) and the bake saw the edit (the lowered top vertices shadow nothing, but their
    positions are in the bake's geometry hash: the bake is fresh)."""
    from shprt_addon.blender.scene.staleness import stale_reason
    box = cube(scene, "box", size=1.0)
    scene.shprt.rays = 16
    _enter_edit_mode(box)
    edit = bmesh.from_edit_mesh(box.data)
    for vertex in edit.verts:
        if vertex.co.z > 0:
            vertex.co.z += 0.5
    bmesh.update_edit_mesh(box.data)
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert box.mode == 'EDIT'
    bpy.ops.object.mode_set(mode='OBJECT')
    assert "SHPRT_T0" in box.data.attributes and len(box.data.attributes["SHPRT_T0"].data) == 24
    assert max(v.co.z for v in box.data.vertices) == pytest.approx(1.0)
    assert stale_reason(box, box.data["shprt"].to_dict(), bpy.context.evaluated_depsgraph_get()) == ""


def test_bake_objects_refuses_an_object_in_edit_mode(scene):
    box = cube(scene, "box", size=1.0)
    _enter_edit_mode(box)
    with pytest.raises(BakeInputError, match=r"'box' is in Edit Mode"):
        bake([box])
    bpy.ops.object.mode_set(mode='OBJECT')
    assert "SHPRT_T0" not in box.data.attributes


def test_cli_bakes_a_file_saved_in_edit_mode(scene, tmp_path):
    """A .blend saved in Edit Mode opens in it; ``bake`` leaves it first and bakes (the saved file holds the
    attributes), instead of writing into the edit copy."""
    box = cube(scene, "box", size=1.0)
    _enter_edit_mode(box)
    blend = save_blend(tmp_path / "editing.blend")
    bpy.ops.object.mode_set(mode='OBJECT')
    out = tmp_path / "out.blend"
    done = run_cli("bake", blend, "--rays", 8, "--save", out)
    assert done.returncode == 0, done
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    mesh = bpy.data.objects["box"].data
    assert "SHPRT_T0" in mesh.attributes and len(mesh.attributes["SHPRT_T0"].data) == 24

"""A mesh holds one bake, the newest: a texel re-bake removes the maps of the bake it replaces that
it does not write again, a vertex bake replaces a texel bake and back, a failed bake changes
nothing, and shprt.clear removes either kind (docs/INTERFACE.md "Texel maps")."""

import bpy
import numpy as np
import pytest

from bake_scenes import run_cli, save_blend
from texel_scenes import image_rgba, uv_grid

pytestmark = pytest.mark.blender

#: A small bake: 16 x 16 texels, 8 rays (seconds per run; the values are not what is tested).
SMALL = ("--resolution", 16, "--rays", 8)


def _plate_blend(scene, path):
    """A .blend with a UV grid 'plate' under a roof 'roof' (something to shadow it), nothing baked."""
    uv_grid(scene, "plate", segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    return save_blend(path)


def _bake(blend, out, *flags):
    """``bake BLEND --objects plate FLAGS --save OUT`` as a user runs it; the saved file opened here."""
    result = run_cli("bake", blend, "--objects", "plate", *flags, "--save", out)
    assert result.returncode == 0, result
    bpy.ops.wm.open_mainfile(filepath=str(out))
    return bpy.data.objects["plate"].data


def _plate_images():
    return sorted(image.name for image in bpy.data.images if image.name.startswith("plate_SHPRT_"))


def _shprt_attributes(mesh):
    return sorted(a.name for a in mesh.attributes if a.name.startswith("SHPRT_"))


FLOAT_MAPS = ["plate_SHPRT_T0", "plate_SHPRT_T1", "plate_SHPRT_T2"]


# ----------------------------------------------------------------------------- a texel re-bake

@pytest.mark.parametrize("first, second, kept", [
    (("--method", "M3"), ("--method", "float"), FLOAT_MAPS),                         # codes, then none
    (("--method", "M1"), ("--method", "M4"), ["plate_SHPRT_Q0"] + FLOAT_MAPS),         # 9 bytes, then 4
])
def test_a_texel_rebake_removes_the_maps_its_previous_bake_named_and_keeps_the_users(scene, tmp_path, first,
                                                                                      second, kept):
    """The user's case: re-baking packed codes as float (or as fewer bytes) kept the old <object>_SHPRT_Q*
    images, with fake users, in the .blend forever. Now only what the newest bake wrote stays, and an
    image of the user's that merely shares the prefix (never named by a bake) stays too."""
    blend = _plate_blend(scene, tmp_path / "plate.blend")
    mesh = _bake(blend, tmp_path / "first.blend", "--target", "texels", *SMALL, *first)
    assert set(_plate_images()) > set(kept) and mesh["shprt_texels"]["maps"]
    users = bpy.data.images.new("plate_SHPRT_Q7", 4, 4)          # the user's own, named like a code map
    users.use_fake_user = True
    again = save_blend(tmp_path / "again.blend")
    mesh = _bake(again, tmp_path / "second.blend", "--target", "texels", *SMALL, *second)
    assert _plate_images() == sorted(kept + ["plate_SHPRT_Q7"])
    assert sorted(mesh["shprt_texels"]["maps"]) == kept


def test_a_texel_rebake_without_bounces_removes_the_rgb_maps(scene, tmp_path):
    """A bake with bounces writes RGB maps <object>_SHPRT_TR*, _TG*, _TB* (and their RGB code maps); one
    without bounces after it leaves none of them behind."""
    blend = _plate_blend(scene, tmp_path / "plate.blend")
    mesh = _bake(blend, tmp_path / "first.blend", "--target", "texels", *SMALL, "--bounces", 1, "--method", "M2")
    codes = [n for names in mesh["shprt_texels"]["rgb_code_maps"].values() for n in names]
    assert "plate_SHPRT_TR0" in _plate_images() and codes and set(codes) <= set(_plate_images())
    mesh = _bake(save_blend(tmp_path / "again.blend"), tmp_path / "second.blend", "--target", "texels", *SMALL)
    assert _plate_images() == FLOAT_MAPS
    assert "rgb_maps" not in mesh["shprt_texels"] and "rgb_code_maps" not in mesh["shprt_texels"]


def test_a_failed_texel_rebake_keeps_the_previous_maps_and_metadata(scene, monkeypatch):
    """Through the operator: a packed bake, then a float re-bake whose map writing fails. The code maps
    and the metadata of the first are all still there, bit for bit."""
    plate = uv_grid(scene, "plate", segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    plate.select_set(True)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.bake_target, settings.method = 'TEXELS', 'M3'
    settings.texel_width = settings.texel_height = 16
    settings.rays = 8
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    before = {name: image_rgba(name).copy() for name in _plate_images()}
    metadata = plate.data["shprt_texels"].to_dict()
    assert "plate_SHPRT_Q1" in before
    import shprt_addon.blender.scene.texel_images as texel_images

    def failing_store(image, texel_map, *where):
        raise OSError("disk full")
    monkeypatch.setattr(texel_images, "_store", failing_store)
    settings.method = 'FLOAT'
    with pytest.raises(RuntimeError, match="disk full"):
        bpy.ops.shprt.bake()
    assert _plate_images() == sorted(before)
    assert all(np.array_equal(image_rgba(name), pixels) for name, pixels in before.items())
    assert plate.data["shprt_texels"].to_dict() == metadata


# ----------------------------------------------------------------------------- one kind replaces the other

@pytest.mark.parametrize("first, second", [('TEXELS', 'VERTICES'), ('VERTICES', 'TEXELS')])
def test_a_failed_bake_of_the_other_kind_leaves_the_first_bake_whole(scene, monkeypatch, first, second):
    """The replacement happens at commit only: a bake of the other kind that fails while writing (its
    attributes, or its maps) leaves the mesh's bake, attributes or maps and metadata, as it was."""
    import shprt_addon.blender.scene.attributes as attributes
    import shprt_addon.blender.scene.texel_images as texel_images
    plate = uv_grid(scene, "plate", segments=2)
    plate.select_set(True)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.bake_target, settings.method, settings.rays, settings.assign_preview = first, 'M2', 8, False
    settings.texel_width = settings.texel_height = 16
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    keys = sorted(k for k in plate.data.keys() if k.startswith("shprt"))
    attributes_before, images_before = _shprt_attributes(plate.data), _plate_images()

    def failing(*args, **kwargs):
        raise OSError("disk full")
    monkeypatch.setattr(attributes, "_stage", failing)
    monkeypatch.setattr(texel_images, "_store", failing)
    settings.bake_target = second
    with pytest.raises(RuntimeError, match="disk full"):
        bpy.ops.shprt.bake()
    assert sorted(k for k in plate.data.keys() if k.startswith("shprt")) == keys
    assert _shprt_attributes(plate.data) == attributes_before and _plate_images() == images_before
    assert bool(attributes_before) == (first == 'VERTICES') and bool(images_before) == (first == 'TEXELS')


def test_a_vertex_bake_replaces_a_texel_bake(scene, tmp_path):
    """The mesh carried both bakes, and glTF export, the preview and render-preview picked either. Now
    the vertex bake's commit removes the texel bake's metadata and its maps."""
    blend = _plate_blend(scene, tmp_path / "plate.blend")
    mesh = _bake(blend, tmp_path / "texels.blend", "--target", "texels", *SMALL, "--method", "M2")
    assert "shprt_texels" in mesh and _plate_images()
    mesh = _bake(save_blend(tmp_path / "again.blend"), tmp_path / "vertices.blend", "--rays", 8)
    assert "shprt" in mesh and "SHPRT_T0" in mesh.attributes
    assert "shprt_texels" not in mesh and _plate_images() == []


def test_a_texel_bake_replaces_a_vertex_bake_and_its_gltf_has_only_the_maps(scene, tmp_path):
    """The other way: the texel bake's commit removes the SHPRT_* attributes and the vertex metadata, and
    its glTF file carries the maps, with no _SHPRT_* vertex attribute of the bake it replaced."""
    from gltf_files import Glb
    blend = _plate_blend(scene, tmp_path / "plate.blend")
    mesh = _bake(blend, tmp_path / "vertices.blend", "--rays", 8, "--method", "M2")
    assert _shprt_attributes(mesh) and "shprt" in mesh
    colours = mesh.color_attributes.new("Col", 'BYTE_COLOR', 'CORNER')      # the user's, kept as render colour
    mesh.color_attributes.active_color_name = mesh.color_attributes.default_color_name = colours.name
    again = save_blend(tmp_path / "again.blend")
    out = tmp_path / "texels.glb"
    result = run_cli("bake", again, "--objects", "plate", "--target", "texels", *SMALL, "--save",
                     tmp_path / "texels.blend", "--gltf", out)
    assert result.returncode == 0, result
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "texels.blend"))
    mesh = bpy.data.objects["plate"].data
    assert _shprt_attributes(mesh) == [] and "shprt" not in mesh and "shprt_texels" in mesh
    assert mesh.color_attributes.default_color_name == "Col" and mesh.color_attributes.active_color_name == "Col"
    glb = Glb(out)
    assert glb.mesh("plate")["extras"]["shprt"]["maps"]["textures"]
    assert not [a for a in glb.primitive("plate")["attributes"] if a.startswith("_SHPRT_")]


def test_the_panels_bakes_switch_kind_and_the_preview_follows(scene):
    """Through the operator with Preview After Bake: texels, then vertices, then texels again. Each bake
    leaves only its own kind, the object shows that kind's preview, and the panel reports that bake."""
    from shprt_addon.blender.preview.material import shows_preview
    from shprt_addon.blender.ui.panel import bake_status, objects_showing_bake
    plate = uv_grid(scene, "plate", segments=2)
    plate.select_set(True)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.assign_preview, settings.rays = True, 8
    settings.texel_width = settings.texel_height = 16
    settings.bake_target = 'TEXELS'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert shows_texel_preview(plate) and (bake_status(plate)[0] or {}).get("target") == "texels"
    assert objects_showing_bake(scene) == ["plate"]
    settings.bake_target = 'VERTICES'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "shprt_texels" not in plate.data and _plate_images() == []
    assert shows_preview(plate), [slot.material for slot in plate.material_slots]
    assert bake_status(plate)[0]["domain"] and "target" not in bake_status(plate)[0]
    assert objects_showing_bake(scene) == ["plate"]
    settings.bake_target = 'TEXELS'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert _shprt_attributes(plate.data) == [] and "shprt" not in plate.data
    assert shows_texel_preview(plate) and _plate_images() == FLOAT_MAPS


def test_clear_removes_a_texel_bake_and_its_maps(scene):
    """shprt.clear (the panel's Clear) removed SHPRT_* attributes only: a texel bake's metadata and maps
    stayed. Now it removes them, and nothing of the user's (an image sharing the prefix, a material)."""
    plate = uv_grid(scene, "plate", segments=2)
    own = bpy.data.materials.new("painted")
    plate.data.materials.append(own)
    users = bpy.data.images.new("plate_SHPRT_notes", 4, 4)
    users.use_fake_user = True
    plate.select_set(True)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.bake_target, settings.method, settings.assign_preview, settings.rays = 'TEXELS', 'M4', True, 8
    settings.texel_width = settings.texel_height = 16
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "plate_SHPRT_Q0" in _plate_images() and shows_texel_preview(plate)
    assert bpy.ops.shprt.clear() == {'FINISHED'}
    assert "shprt_texels" not in plate.data and _plate_images() == ["plate_SHPRT_notes"]
    assert plate.material_slots[0].link == 'DATA' and plate.material_slots[0].material == own


def shows_texel_preview(obj):
    """Whether obj's first slot shows its texel preview material (preview/texel_material.py's name)."""
    material = obj.material_slots[0].material if obj.material_slots else None
    return material is not None and material.name == f"SHPRT Texel Preview ({obj.name})"


@pytest.mark.parametrize("first, second", [('VERTICES', 'TEXELS'), ('TEXELS', 'VERTICES')])
def test_a_bake_of_the_other_kind_without_preview_drops_the_replaced_bakes_preview(scene, first, second):
    """A mesh that had no material gets the preview of its first bake in its own slot (Preview After Bake).
    A bake of the other kind with Preview After Bake off replaced the bake but left that preview, which then
    read attributes or maps that were gone: the viewport showed the mesh black (vertex preview) or pink
    (texel preview, its maps removed). Now the mesh has no material again, as after Clear; and with Preview
    After Bake on it shows the new bake's preview (test_the_panels_bakes_switch_kind_and_the_preview_follows)."""
    from texel_scenes import panel_baked_plate
    plate = panel_baked_plate(scene, first, assign_preview=True)
    settings = scene.shprt
    assert len(plate.data.materials) == 1 and plate.material_slots[0].material is not None
    settings.assign_preview, settings.bake_target = False, second
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert list(plate.data.materials) == [], [m.name for m in plate.data.materials if m]
    assert not any(slot.material for slot in plate.material_slots)

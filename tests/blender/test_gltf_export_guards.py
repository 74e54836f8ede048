"""glTF exports that must not end in a file missing shprt's data, and colours that must not carry it.

- A texel bake of 4 or 5 bands has no glTF form (its maps go as 8-bit codes, 3 bands at most):
  ``bake --target texels --bands 4 --gltf`` is refused before the bake, shprt.export_gltf refuses
  a scene holding such a bake, Blender's own export leaves its data out with a warning.
- Blender's exporter catches an exception inside an add-on's hook, logs it and writes the file
  anyway: shprt's entry points (--gltf, shprt.export_gltf) fail instead and write no file.
- No SHPRT_* colour attribute becomes a COLOR_n: a stale bake's file has no shprt-derived data at all,
  an up-to-date one has the AO as COLOR_0 (docs/INTERFACE.md "glTF").
"""

import math
import os

import bpy
import numpy as np
import pytest

from bake_scenes import bake, cube, run_cli, save_blend
from gltf_files import Glb, export_gltf, shprt_helpers_left
from texel_scenes import texel_bake, uv_grid

pytestmark = pytest.mark.blender

#: The AO colour is T0 / (sqrt(pi) / 2) of the float32 transfer in the file, clamped to [0, 1], written
#: as float32: both float32 roundings of values <= 1 (as test_gltf_bad_input.AO_ATOL).
AO_ATOL = 2.5e-7
PI_Y00 = math.sqrt(math.pi) / 2


def _texel_bake_of(scene, bands):
    """A UV grid 'plate' baked into 8 x 8 texel maps with ``bands`` bands (float)."""
    from shprt_addon.blender.bake.texel_bake import bake_texels
    from shprt_addon.core.bake.transfer import TransferSettings
    from shprt_addon.core.texels.texel_settings import TexelSettings
    plate = uv_grid(scene, "plate", segments=2)
    bake_texels([plate], bpy.context.evaluated_depsgraph_get(), TransferSettings(bands=bands, rays=8),
                TexelSettings(8, 8, None, 1, None))
    assert plate.data["shprt_texels"]["bands"] == bands
    return plate


def _colour_attributes(glb):
    return {mesh["name"]: sorted(a for p in mesh["primitives"] for a in p["attributes"] if a.startswith("COLOR_"))
            for mesh in glb.json["meshes"]}


# ----------------------------------------------------------------------------- 4 and 5 band texel bakes

@pytest.mark.parametrize("bands", [4, 5])
def test_cli_texel_gltf_of_4_or_5_bands_is_refused_before_the_bake(scene, tmp_path, bands):
    """The sweep's case: it printed the hook's error, exited 0 and wrote a file with no maps. Now: exit 2,
    one line naming the bands and the limit, nothing traced, no file."""
    uv_grid(scene, "plate", segments=2)
    blend = save_blend(tmp_path / "plate.blend")
    out = tmp_path / "t.glb"
    result = run_cli("bake", blend, "--target", "texels", "--resolution", 8, "--rays", 8, "--bands", bands,
                     "--gltf", out)
    assert result.returncode == 2, result
    assert len(result.errors) == 1 and f"{bands} bands" in result.errors[0] and "3 bands at most" in result.errors[0]
    assert not result.progress and "baked" not in result.stdout, result      # refused before reading the scene
    assert not out.exists() and os.listdir(tmp_path) == ["plate.blend"]


def test_cli_texel_bake_of_4_bands_without_gltf_still_bakes(scene, tmp_path):
    """The refusal is about --gltf only: the same bake kept in a .blend goes on."""
    uv_grid(scene, "plate", segments=2)
    blend = save_blend(tmp_path / "plate.blend")
    result = run_cli("bake", blend, "--target", "texels", "--resolution", 8, "--rays", 8, "--bands", 4,
                     "--save", tmp_path / "out.blend")
    assert result.returncode == 0, result
    assert (tmp_path / "out.blend").exists()


def test_export_operator_refuses_a_scene_with_a_4_band_texel_bake(scene, gltf_hooks, tmp_path):
    """shprt.export_gltf: one error line naming the mesh and no file; Blender's own export writes the file
    with the mesh but without any shprt data (no maps, no extras.shprt or shprt_texels) and says why."""
    _texel_bake_of(scene, 4)
    out = tmp_path / "t.glb"
    with pytest.raises(RuntimeError, match=r"mesh 'plate': a texel bake of 4 bands cannot be exported") as failure:
        bpy.ops.shprt.export_gltf(filepath=str(out))
    assert "\n" not in str(failure.value).strip()
    assert not out.exists() and os.listdir(tmp_path) == []
    assert export_gltf(out) == {'FINISHED'}
    glb = Glb(out)
    assert "shprt" not in str(glb.mesh("plate").get("extras", {}))
    assert not glb.json.get("images") and not glb.json.get("textures")
    assert shprt_helpers_left() == []


def test_a_3_band_texel_bake_still_exports_its_maps(scene, gltf_hooks, tmp_path):
    """The other side of the limit: 3 bands go as M1 code maps through the operator."""
    _texel_bake_of(scene, 3)
    out = tmp_path / "t.glb"
    assert bpy.ops.shprt.export_gltf(filepath=str(out)) == {'FINISHED'}
    extras = Glb(out).mesh("plate")["extras"]["shprt"]
    assert extras["bands"] == 3 and extras["method"] == "M1" and len(extras["maps"]["textures"]) == 3


# ----------------------------------------------------------------------------- a failing hook fails the export

def test_cli_gltf_fails_when_the_export_hook_fails(scene, tmp_path):
    """``bake --objects box --gltf`` of a scene whose other mesh holds a texel bake from before the
    staleness record (nothing to check it against: up to date) whose UV map was renamed since: the hook
    cannot lay the maps out. Blender's exporter would log it and write the file; the command exits 2 with
    one line naming the mesh and the UV map, and writes nothing. (A bake that records its UV map is stale
    after the rename instead: left out with a warning, test_a_texel_bake_whose_uv_map_or_maps_changed_...)"""
    cube(scene, "box", location=(3, 0, 0))       # before the bake: a box appearing after it makes the plate stale
    plate = _texel_bake_of(scene, 3)
    for key in ("inputs_hash", "uv_hash"):
        del plate.data["shprt_texels"][key]
    plate.data.uv_layers[0].name = "Renamed"
    blend = save_blend(tmp_path / "scene.blend")
    out = tmp_path / "out.glb"
    result = run_cli("bake", blend, "--objects", "box", "--rays", 4, "--gltf", out)
    assert result.returncode == 2, result
    assert len(result.errors) == 1, result
    assert "mesh 'plate'" in result.errors[0] and "UV map 'UVMap'" in result.errors[0], result.errors
    assert "Traceback" not in result.stderr
    assert "shprt: wrote" not in result.stdout + result.stderr
    assert sorted(os.listdir(tmp_path)) == ["scene.blend"]


def test_export_operator_fails_whole_when_a_hook_raises(scene, gltf_hooks, tmp_path, monkeypatch):
    """Any exception inside a hook (here the vertex bake's preparation, made to fail): the operator reports
    one error line naming it, the file that was at the path stays as it was, no staging file or helper
    is left, and the next export works."""
    from shprt_addon.blender.export import gltf_export
    box = cube(scene, "box")
    bake([box], rays=8)
    out = tmp_path / "out.glb"
    out.write_bytes(b"the user's older file")

    def broken(*args, **kwargs):
        raise ArithmeticError("made to fail")
    monkeypatch.setattr(gltf_export, "prepare_mesh", broken)
    with pytest.raises(RuntimeError, match=r"failed: made to fail \(ArithmeticError in shprt's pre_export_hook\)"):
        bpy.ops.shprt.export_gltf(filepath=str(out))
    assert out.read_bytes() == b"the user's older file"
    assert os.listdir(tmp_path) == ["out.glb"] and shprt_helpers_left() == []
    monkeypatch.undo()
    assert bpy.ops.shprt.export_gltf(filepath=str(out)) == {'FINISHED'}
    assert Glb(out).shprt_extras("box")["method"] == "float"


# ----------------------------------------------------------------------------- no SHPRT_* colour as COLOR_n

@pytest.mark.parametrize("entry", ["operator", "exporter"])
def test_a_stale_bake_exports_no_colour_from_its_attributes(scene, gltf_hooks, tmp_path, entry):
    """The sweep's case: a mesh without a material, baked and then moved. Its SHPRT_T0 came out as COLOR_0
    ('export all vertex colors' stayed on once the stale mesh was left out). Now neither shprt's operator
    nor Blender's export writes any COLOR_n, _SHPRT_* attribute or shprt extras for it."""
    box = cube(scene, "box")
    bake([box], rays=8)
    box.location.x += 0.3
    bpy.context.view_layer.update()
    out = tmp_path / "stale.glb"
    if entry == "operator":
        assert bpy.ops.shprt.export_gltf(filepath=str(out)) == {'FINISHED'}
    else:
        assert export_gltf(out) == {'FINISHED'}
    glb = Glb(out)
    assert _colour_attributes(glb) == {"box": []}
    assert not [a for a in glb.primitive("box")["attributes"] if a.startswith("_SHPRT_")]
    assert "shprt" not in str(glb.mesh("box").get("extras", {})) and "shprt" not in str(glb.json["scenes"][0])
    assert bpy.context.scene.render.engine == 'CYCLES' and shprt_helpers_left() == []


def test_an_up_to_date_export_writes_the_ao_as_colour_0_even_with_shprt_t0_as_render_colour(scene, gltf_hooks,
                                                                                             tmp_path):
    """A mesh without a material whose render colour is SHPRT_T0 (the user clicked it): Blender's exporter
    writes a material-less mesh's render colour as COLOR_0, which would be the clamped transfer. COLOR_0 is
    the AO (T0 / (sqrt(pi) / 2) of the file's _SHPRT_T0, clamped), the only COLOR_n, and the render colour
    is SHPRT_T0 again after the export."""
    box = cube(scene, "box")
    bake([box], rays=8)
    box.data.color_attributes.default_color_name = "SHPRT_T0"
    out = tmp_path / "fresh.glb"
    assert export_gltf(out) == {'FINISHED'}
    glb = Glb(out)
    assert _colour_attributes(glb) == {"box": ["COLOR_0"]}
    t0 = glb.attribute("box", "_SHPRT_T0")[:, 0].astype(np.float64)
    colour = glb.attribute("box", "COLOR_0")
    assert colour.shape[1] == 4 and np.all(colour[:, 3] == 1.0)
    expected = np.clip(t0 / PI_Y00, 0.0, 1.0)
    for channel in range(3):
        assert np.allclose(colour[:, channel], expected, rtol=0, atol=AO_ATOL)
    assert box.data.color_attributes.default_color_name == "SHPRT_T0"


def _material_reading(obj, attribute, node_type='ShaderNodeAttribute'):
    """A Principled material on ``obj`` whose Base Color is the colour attribute ``attribute``."""
    material = bpy.data.materials.new(f"reads_{attribute}")
    material.use_nodes = True
    nodes = material.node_tree.nodes
    node = nodes.new(node_type)
    if node_type == 'ShaderNodeAttribute':
        node.attribute_type, node.attribute_name = 'GEOMETRY', attribute
    else:
        node.layer_name = attribute
    material.node_tree.links.new(node.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    obj.data.materials.append(material)


@pytest.mark.parametrize("node_type", ["ShaderNodeAttribute", "ShaderNodeVertexColor"])
@pytest.mark.parametrize("stale", [False, True])
def test_a_material_reading_shprt_t0_as_base_colour_does_not_put_it_in_colour_0(scene, gltf_hooks, tmp_path,
                                                                                   node_type, stale):
    """A material whose Base Color reads SHPRT_T0 (by an Attribute or a Color Attribute node): Blender's
    exporter writes the attribute as COLOR_0. Up to date, COLOR_0 is the AO (known: T0 / (sqrt(pi) / 2)
    of the file's _SHPRT_T0); stale, there is no COLOR_n at all."""
    box = cube(scene, "box")
    bake([box], rays=8)
    _material_reading(box, "SHPRT_T0", node_type)
    if stale:
        box.location.x += 0.3
        bpy.context.view_layer.update()
    out = tmp_path / "material.glb"
    assert bpy.ops.shprt.export_gltf(filepath=str(out)) == {'FINISHED'}
    glb = Glb(out)
    if stale:
        assert _colour_attributes(glb) == {"box": []} and glb.shprt_extras("box") is None
        return
    assert _colour_attributes(glb) == {"box": ["COLOR_0"]}
    t0 = glb.attribute("box", "_SHPRT_T0")[:, 0].astype(np.float64)
    colour = glb.attribute("box", "COLOR_0")
    for channel in range(3):
        assert np.allclose(colour[:, channel], np.clip(t0 / PI_Y00, 0.0, 1.0), rtol=0, atol=AO_ATOL)


def test_a_users_own_colour_in_the_material_still_exports(scene, gltf_hooks, tmp_path):
    """The guard is about shprt's attributes only: a baked mesh whose material reads the user's own colour
    attribute 'paint' keeps it as COLOR_0 (docs: the AO is not written then)."""
    box = cube(scene, "box")
    paint = box.data.color_attributes.new("paint", 'FLOAT_COLOR', 'POINT')
    paint.data.foreach_set("color", np.tile([0.25, 0.5, 0.75, 1.0], len(box.data.vertices)).astype(np.float32))
    bake([box], rays=8)
    _material_reading(box, "paint")
    out = tmp_path / "paint.glb"
    assert bpy.ops.shprt.export_gltf(filepath=str(out)) == {'FINISHED'}
    colour = Glb(out).attribute("box", "COLOR_0")
    assert np.allclose(colour[:, :3], [0.25, 0.5, 0.75], rtol=0, atol=AO_ATOL)


def test_the_exporters_named_vertex_colour_set_to_shprt_t0_is_not_written(scene, gltf_hooks, tmp_path):
    """Blender's export with 'Use Vertex Color: Name' = SHPRT_T0 (a material-carrying mesh): the exporter
    writes that attribute as COLOR_0. COLOR_0 is the AO instead, and the file is otherwise as usual."""
    box = cube(scene, "box")
    bake([box], rays=8)
    box.data.materials.append(bpy.data.materials.new("plain"))
    out = tmp_path / "named.glb"
    assert export_gltf(out, export_vertex_color='NAME', export_vertex_color_name="SHPRT_T0") == {'FINISHED'}
    glb = Glb(out)
    assert _colour_attributes(glb) == {"box": ["COLOR_0"]}
    t0 = glb.attribute("box", "_SHPRT_T0")[:, 0].astype(np.float64)
    assert np.allclose(glb.attribute("box", "COLOR_0")[:, 0], np.clip(t0 / PI_Y00, 0.0, 1.0), rtol=0, atol=AO_ATOL)


# ----------------------------------------------------------------------------- stale texel bakes

#: A texel bake's fingerprints (scene/staleness.py bake_fingerprints), which a bake from before them lacks.
FINGERPRINT_KEYS = ("inputs_hash", "object_inputs_hash", "light_hash", "occluders", "group_hash")


def _texel_baked_plate_under_roof(scene, bounces=0, roof_material=None):
    """A UV grid 'plate' under a roof (of ``roof_material``), texel-baked (16 x 16, 8 rays, ``bounces``)
    through the panel's operator."""
    plate = uv_grid(scene, "plate", segments=2)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    if roof_material is not None:
        roof.data.materials.append(roof_material)
    for obj in scene.objects:
        obj.select_set(obj is plate)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.bake_target, settings.rays, settings.bounces, settings.assign_preview = 'TEXELS', 8, bounces, False
    settings.texel_width = settings.texel_height = 16
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    return plate


def _cli_texel_baked_plate_under_roof(scene, tmp_path):
    """A UV grid 'plate' under a roof, texel-baked (16 x 16, 8 rays) by ``bake --target texels`` into
    tmp_path/baked.blend, which is then open."""
    uv_grid(scene, "plate", segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.5, 0.5, 0.3))
    blend = save_blend(tmp_path / "scene.blend")
    result = run_cli("bake", blend, "--objects", "plate", "--target", "texels", "--resolution", 16, "--rays", 8,
                     "--save", tmp_path / "baked.blend")
    assert result.returncode == 0, result
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "baked.blend"))


def test_a_texel_bake_records_the_vertex_bakes_fingerprints(scene):
    """The texel metadata recorded none of what the staleness check reads; now the same keys as a vertex
    bake's, with the same values for the same group (one shared computation)."""
    from shprt_addon.blender.scene.staleness import bake_fingerprints
    plate = _texel_baked_plate_under_roof(scene)
    metadata = plate.data["shprt_texels"].to_dict()
    expected = bake_fingerprints([plate], bpy.context.evaluated_depsgraph_get(), "scene", None)["plate"]
    assert {key: metadata[key] for key in expected} == expected
    assert metadata["group_hash"] and metadata["baked_at"] and metadata["version"]


def test_a_moved_texel_bake_is_left_out_of_the_cli_gltf_with_the_stale_warning(scene, tmp_path):
    """The user's case: a plate texel-baked, then moved; ``bake --objects roof --gltf`` exported the plate's
    maps as if they still held. Now it is left out with the vertex bake's warning, and the roof's bake goes in."""
    _cli_texel_baked_plate_under_roof(scene, tmp_path)
    bpy.data.objects["plate"].location.z -= 0.1
    moved = save_blend(tmp_path / "moved.blend")
    out = tmp_path / "out.glb"
    result = run_cli("bake", moved, "--objects", "roof", "--rays", 8, "--gltf", out)
    assert result.returncode == 0, result
    text = result.stdout + result.stderr
    assert "shprt: mesh 'plate' exported without PRT data: it was edited or moved after the bake of " in text, text
    assert "; bake it again" in text.split("mesh 'plate' exported without PRT data")[1].splitlines()[0]
    glb = Glb(out)
    assert "shprt" not in str(glb.mesh("plate").get("extras", {}))
    assert not glb.json.get("images") and not glb.json.get("textures")
    assert glb.shprt_extras("roof")["method"] == "float"


@pytest.mark.parametrize("edit, reason", [("moved", "its UV map 'UVMap' was edited after the bake of "),
                                          ("renamed", "its UV map 'UVMap' was removed or renamed after the bake of "),
                                          ("deleted", "its texel map 'plate_SHPRT_T1' is missing (deleted since")])
def test_a_texel_bake_whose_uv_map_or_maps_changed_is_left_out_of_the_gltf(scene, tmp_path, edit, reason):
    """The maps are laid out by the UV map, which no other fingerprint covers: a UV edit alone (the mesh,
    its place and its shadows unchanged) makes the bake stale; a map deleted or resized since cannot be
    exported as baked either (a deleted one once made the mesh go out silently without its maps); each
    is left out with a warning naming why. An up-to-date one exports its maps."""
    _cli_texel_baked_plate_under_roof(scene, tmp_path)
    layer = bpy.data.objects["plate"].data.uv_layers["UVMap"]
    if edit == "moved":
        layer.uv[0].vector = (layer.uv[0].vector[0] + 0.25, layer.uv[0].vector[1])
    elif edit == "renamed":
        layer.name = "Other"
    else:
        bpy.data.images.remove(bpy.data.images["plate_SHPRT_T1"])
    changed = save_blend(tmp_path / "changed.blend")
    for path, stale in ((tmp_path / "baked.blend", False), (changed, True)):
        out = tmp_path / "out.glb"
        result = run_cli("bake", path, "--objects", "roof", "--rays", 8, "--gltf", out)
        assert result.returncode == 0, result
        text = result.stdout + result.stderr
        assert (f"shprt: mesh 'plate' exported without PRT data: {reason}" in text) is stale, text
        assert ("shprt" in str(Glb(out).mesh("plate").get("extras", {}))) is not stale


@pytest.mark.parametrize("change", ["light", "roof"])
def test_a_texel_bake_whose_light_or_shadow_changed_is_left_out_by_the_operator(scene, gltf_hooks, tmp_path,
                                                                                capfd, change):
    """The other fingerprints: a new stored light, or the roof that shadows the plate moved."""
    from shprt_addon.blender.scene.light_store import store_light
    store_light(scene, np.ones((9, 3)), "grey")                 # the light the bake is for
    plate = _texel_baked_plate_under_roof(scene)
    if change == "light":
        store_light(scene, 2 * np.ones((9, 3)), "brighter")
        reason = "the light changed after the bake of "
    else:
        bpy.data.objects["roof"].location.x += 0.2
        reason = "something that casts shadows on it changed, appeared or went away after the bake of "
    bpy.context.view_layer.update()
    capfd.readouterr()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "t.glb")) == {'FINISHED'}
    text = "".join(capfd.readouterr())
    assert f"shprt: mesh 'plate' exported without PRT data: {reason}" in text, text[-3000:]
    assert "shprt" not in str(Glb(tmp_path / "t.glb").mesh("plate").get("extras", {}))
    assert plate.data["shprt_texels"]          # left out of the file, not removed from the mesh


def test_a_texel_map_resized_since_the_bake_is_left_out_by_the_operator(scene, gltf_hooks, tmp_path, capfd):
    """Image > Resize on one of the maps (in memory: a saved .blend keeps the packed original) would have
    the maps read at two sizes; the mesh goes out without its PRT data, with the warning naming the map."""
    plate = _texel_baked_plate_under_roof(scene)
    name = plate.data["shprt_texels"]["maps"][1]
    width, height = plate.data["shprt_texels"]["resolution"]
    bpy.data.images[name].scale(4, 4)
    capfd.readouterr()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "t.glb")) == {'FINISHED'}
    text = "".join(capfd.readouterr())
    assert (f"shprt: mesh 'plate' exported without PRT data: its texel map '{name}' is 4 x 4, not the bake's "
            f"{width} x {height}") in text, text[-3000:]
    assert "shprt" not in str(Glb(tmp_path / "t.glb").mesh("plate").get("extras", {}))


def test_an_up_to_date_texel_bake_and_one_from_before_fingerprints_export_their_maps(scene, gltf_hooks, tmp_path):
    """Unchanged, the maps go into the file. A texel bake from before the fingerprints (none in its
    metadata) recorded nothing to check: it exports as it did, even after a move."""
    plate = _texel_baked_plate_under_roof(scene)
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "fresh.glb")) == {'FINISHED'}
    assert Glb(tmp_path / "fresh.glb").mesh("plate")["extras"]["shprt"]["maps"]["textures"]
    for key in FINGERPRINT_KEYS:
        del plate.data["shprt_texels"][key]
    plate.location.z -= 0.1
    bpy.context.view_layer.update()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "old.glb")) == {'FINISHED'}
    assert Glb(tmp_path / "old.glb").mesh("plate")["extras"]["shprt"]["maps"]["textures"]


def test_the_panel_says_when_a_texel_bake_is_stale(scene):
    """The panel's per-object box showed 'not baked' for a texel-baked object; now its bake, and 'Stale: ...'
    once it moved (nothing while it is up to date)."""
    from test_panel_draw import draw
    plate = _texel_baked_plate_under_roof(scene)
    labels = draw(bpy.context).labels
    assert "Active object: not baked" not in labels
    assert any("texels 16 x 16 on 'UVMap'" in text for text in labels), labels
    assert not any(text.startswith("Stale") for text in labels), labels
    plate.location.z -= 0.1
    bpy.context.view_layer.update()
    labels = draw(bpy.context).labels
    assert any(text.startswith("Stale: it was edited or moved after the bake of") for text in labels), labels


def test_a_texel_bake_with_bounces_is_stale_once_a_colour_it_read_changed(scene, gltf_hooks, tmp_path, capfd):
    """With bounces the texel bake read the materials' colours, as a vertex bake with bounces does: it keeps
    their fingerprint too, and a new colour on the roof leaves the plate out."""
    from bounce_scenes import diffuse_material
    red = diffuse_material("red", (0.8, 0.1, 0.1))
    plate = _texel_baked_plate_under_roof(scene, bounces=1, roof_material=red)
    assert plate.data["shprt_texels"]["albedo_hash"]
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "fresh.glb")) == {'FINISHED'}
    assert Glb(tmp_path / "fresh.glb").mesh("plate")["extras"]["shprt"]["maps"]["textures"]
    next(n for n in red.node_tree.nodes if n.type == 'BSDF_DIFFUSE').inputs["Color"].default_value = (0.1, 0.8, 0.1, 1)
    bpy.context.view_layer.update()
    capfd.readouterr()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "green.glb")) == {'FINISHED'}
    text = "".join(capfd.readouterr())
    assert "shprt: mesh 'plate' exported without PRT data: a material colour its bounces read changed" in text, \
        text[-3000:]
    assert "shprt" not in str(Glb(tmp_path / "green.glb").mesh("plate").get("extras", {}))


@pytest.mark.parametrize("edit", ["deleted", "resized"])
def test_a_texel_bake_whose_rgb_map_was_deleted_or_resized_is_left_out_of_the_gltf(scene, gltf_hooks, tmp_path,
                                                                                   capfd, edit):
    """A texel bake with bounces also names its RGB maps (``rgb_maps``): one deleted since made the mesh go
    out silently without its bounced light (the direct maps only, as a bake without bounces), one resized
    failed the whole export in the hook (maps read at two sizes). Either is left out with the warning naming
    the map, as a deleted or resized direct map is."""
    plate = _texel_baked_plate_under_roof(scene, bounces=1)
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "fresh.glb")) == {'FINISHED'}
    assert Glb(tmp_path / "fresh.glb").mesh("plate")["extras"]["shprt"]["maps"]["rgb_textures"]
    name = plate.data["shprt_texels"]["rgb_maps"][1]
    if edit == "deleted":
        bpy.data.images.remove(bpy.data.images[name])
        reason = f"its texel map '{name}' is missing (deleted since"
    else:
        bpy.data.images[name].scale(4, 4)
        reason = f"its texel map '{name}' is 4 x 4, not the bake's 16 x 16"
    capfd.readouterr()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "changed.glb")) == {'FINISHED'}
    text = "".join(capfd.readouterr())
    assert f"shprt: mesh 'plate' exported without PRT data: {reason}" in text, text[-3000:]
    assert "shprt" not in str(Glb(tmp_path / "changed.glb").mesh("plate").get("extras", {}))


@pytest.mark.parametrize("target", ['VERTICES', 'TEXELS'])
def test_an_export_from_edit_mode_keeps_an_up_to_date_bake(scene, gltf_hooks, tmp_path, capfd, target):
    """Blender's exporter leaves Edit Mode itself, but after shprt's pre-export hook, which checked the bakes
    in Edit Mode, where the evaluated mesh holds none of the mesh's arrays: a bake just made (vertex or texel)
    was left out as 'edited or moved'. The hook now leaves Edit Mode first, as the exporter then does."""
    from texel_scenes import panel_baked_plate
    panel_baked_plate(scene, target)
    bpy.ops.object.mode_set(mode='EDIT')
    capfd.readouterr()
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "edit.glb")) == {'FINISHED'}
    text = "".join(capfd.readouterr())
    assert "exported without PRT data" not in text, text[-3000:]
    assert "shprt" in str(Glb(tmp_path / "edit.glb").mesh("plate").get("extras", {}))

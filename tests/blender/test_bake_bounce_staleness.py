"""Staleness of a bake with bounces: the colours its gather read are part of what it saw.

A ball baked with one bounce over a coloured plane reads stale in the panel once the plane's
Base Color, its image texture's pixels or file, or its colour attribute changes, and fresh
again when the colour is put back; the same ball baked without bounces, or with an --albedo
override, stays fresh through every colour edit. The glTF export leaves a bake made stale by a
colour edit out, as for any stale bake.
"""

import bpy
import numpy as np
import pytest

from bake_scenes import bake, grid, uv_sphere
from bounce_scenes import diffuse_material
from gltf_files import Glb, export_gltf
from world_scenes import float_image
from shprt_addon.blender.scene.light_store import store_light
from shprt_addon.blender.scene.materials import PREVIEW_MATERIAL_TAG
from shprt_addon.blender.ui.panel import bake_status
from shprt_addon.core.bake.bounces import BounceSettings

pytestmark = pytest.mark.blender

#: A constant white light, 3 bands (only its identity matters here).
WHITE = np.zeros((9, 3))
WHITE[0] = 3.5449077
COLOUR_CHANGED = "a material colour its bounces read changed"


def _ball_over_plane(scene):
    plane = grid(scene, "plane", segments=4, size=4.0)
    ball = uv_sphere(scene, "ball", segments=12, rings=6, radius=0.5, location=(0, 0, 0.6))
    store_light(scene, WHITE, "white")
    return ball, plane


def _panel_stale_line(obj):
    """What the panel's per-object box says of staleness (its cache follows depsgraph updates)."""
    bpy.context.view_layer.update()
    _, stale = bake_status(obj)
    return stale


def _diffuse_colour(material):
    return material.node_tree.nodes["Diffuse BSDF"].inputs["Color"]


@pytest.mark.parametrize("bounces", [0, 1])
def test_a_base_colour_change_makes_only_a_bounce_bake_stale(scene, bounces):
    """With bounces the plane's colour edit makes the ball stale, put back it is fresh; without bounces the
    ball never reads stale, and its metadata holds no albedo fingerprint."""
    ball, plane = _ball_over_plane(scene)
    material = diffuse_material("red", (0.8, 0.1, 0.1))
    plane.data.materials.append(material)
    bake([ball], rays=16, bounces=BounceSettings(bounces))
    assert ("albedo_hash" in ball.data["shprt"]) == (bounces > 0)
    assert _panel_stale_line(ball) == ""
    _diffuse_colour(material).default_value = (0.1, 0.8, 0.1, 1.0)
    assert _panel_stale_line(ball).startswith(COLOUR_CHANGED) if bounces else _panel_stale_line(ball) == ""
    _diffuse_colour(material).default_value = (0.8, 0.1, 0.1, 1.0)
    assert _panel_stale_line(ball) == ""
    plane.data.materials[0] = diffuse_material("blue", (0.1, 0.1, 0.8))        # another material in the slot
    assert _panel_stale_line(ball).startswith(COLOUR_CHANGED) if bounces else _panel_stale_line(ball) == ""


def test_the_balls_own_colour_counts_too(scene):
    """The ball's own material is read where its rays hit itself (and by the plane's rays): its colour edit
    makes a one-bounce bake of the pair stale."""
    ball, plane = _ball_over_plane(scene)
    own = diffuse_material("white", (0.8, 0.8, 0.8))
    ball.data.materials.append(own)
    bake([ball, plane], rays=16, bounces=BounceSettings(1))
    assert _panel_stale_line(plane) == ""
    _diffuse_colour(own).default_value = (0.2, 0.2, 0.2, 1.0)
    assert _panel_stale_line(plane).startswith(COLOUR_CHANGED)
    assert _panel_stale_line(ball).startswith(COLOUR_CHANGED)


def _textured(name, image):
    material = diffuse_material(name, (1.0, 1.0, 1.0))
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    tree.links.new(node.outputs["Color"], tree.nodes["Diffuse BSDF"].inputs["Color"])
    return material, node


def test_an_image_textures_pixels_or_file_make_it_stale(scene, tmp_path):
    """Painting the plane's texture (new pixels) makes the ball stale; painting the old pixels back makes it
    fresh; pointing the node at another image file makes it stale."""
    ball, plane = _ball_over_plane(scene)
    plane.data.uv_layers.new(name="UVMap")
    blue = np.tile([0.1, 0.1, 0.9], (4, 4, 1))
    image = float_image("paint", blue, pack=False)
    material, node = _textured("textured", image)
    plane.data.materials.append(material)
    bake([ball], rays=16, bounces=BounceSettings(1))
    assert _panel_stale_line(ball) == ""
    rgba = np.ones((4, 4, 4), np.float32)
    rgba[..., :3] = [0.9, 0.1, 0.1]
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.update_tag()          # what painting does: the depsgraph hears of the image
    assert _panel_stale_line(ball).startswith(COLOUR_CHANGED)
    rgba[..., :3] = blue
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.update_tag()          # what painting does: the depsgraph hears of the image
    assert _panel_stale_line(ball) == ""
    other = float_image("other", blue, pack=False)
    path = tmp_path / "other.exr"
    other.filepath_raw = str(path)
    other.file_format = 'OPEN_EXR'
    other.save()
    node.image = bpy.data.images.load(str(path))
    assert _panel_stale_line(ball).startswith(COLOUR_CHANGED)


def test_a_colour_attribute_change_makes_it_stale(scene):
    """The plane's colours come from a colour attribute: repainting one vertex makes the ball stale."""
    ball, plane = _ball_over_plane(scene)
    colours = plane.data.color_attributes.new("paint", 'FLOAT_COLOR', 'POINT')
    colours.data.foreach_set("color", np.tile([0.9, 0.1, 0.1, 1.0], len(plane.data.vertices)).astype(np.float32))
    material = diffuse_material("painted", (1.0, 1.0, 1.0))
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeVertexColor")
    node.layer_name = "paint"
    tree.links.new(node.outputs["Color"], tree.nodes["Diffuse BSDF"].inputs["Color"])
    plane.data.materials.append(material)
    bake([ball], rays=16, bounces=BounceSettings(1))
    assert _panel_stale_line(ball) == ""
    plane.data.color_attributes["paint"].data[3].color = (0.1, 0.9, 0.1, 1.0)
    plane.data.update()
    assert _panel_stale_line(ball).startswith(COLOUR_CHANGED)


def test_an_albedo_override_ignores_the_materials(scene):
    """--albedo's bake read no material: the plane's colour edit leaves it fresh."""
    ball, plane = _ball_over_plane(scene)
    material = diffuse_material("red", (0.8, 0.1, 0.1))
    plane.data.materials.append(material)
    bake([ball], rays=16, bounces=BounceSettings(1), albedo=(0.5, 0.5, 0.5))
    assert "albedo_hash" not in ball.data["shprt"]
    _diffuse_colour(material).default_value = (0.1, 0.8, 0.1, 1.0)
    assert _panel_stale_line(ball) == ""


def test_the_gltf_export_leaves_a_bake_out_after_a_colour_edit(scene, gltf_hooks, tmp_path, capfd):
    """Exported after the plane's colour changed, the ball's mesh carries no _SHPRT_* attribute and the
    export warns; the plane (baked without bounces) keeps its PRT data."""
    ball, plane = _ball_over_plane(scene)
    material = diffuse_material("red", (0.8, 0.1, 0.1))
    plane.data.materials.append(material)
    bake([ball], rays=16, bounces=BounceSettings(1))
    bake([plane], rays=16)
    _diffuse_colour(material).default_value = (0.1, 0.8, 0.1, 1.0)
    capfd.readouterr()
    export_gltf(tmp_path / "recoloured.glb")
    text = "".join(capfd.readouterr())
    glb = Glb(tmp_path / "recoloured.glb")
    assert "shprt: mesh 'ball' exported without PRT data" in text, text[-3000:]
    assert not [a for a in glb.primitive("ball")["attributes"] if a.startswith("_SHPRT")]
    assert [a for a in glb.primitive("plane")["attributes"] if a.startswith("_SHPRT")]


def test_preview_after_bake_on_a_mesh_without_material_keeps_the_bounce_bake_fresh(scene, capfd):
    """Bake Selected with bounces on meshes that have no material (Preview After Bake on, the default):
    the grey preview material it then puts in their empty slots is not a colour the gather read, so the
    bake is fresh at once, a second bake reads the same (same fingerprint) and names no material."""
    ball, plane = _ball_over_plane(scene)
    scene.shprt.bounces, scene.shprt.rays = 1, 16
    for obj in (ball, plane):
        obj.select_set(True)
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert ball.data.materials[0][PREVIEW_MATERIAL_TAG], "the preview is on the mesh's own slot"
    assert (_panel_stale_line(ball), _panel_stale_line(plane)) == ("", "")
    fingerprint = ball.data["shprt"]["albedo_hash"]
    capfd.readouterr()
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "albedo cannot be read" not in capfd.readouterr().out
    assert ball.data["shprt"]["albedo_hash"] == fingerprint

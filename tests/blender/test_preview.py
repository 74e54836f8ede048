"""The viewport preview: Cycles renders the SHPRT Preview material as the numpy reconstruction,
the decoded/difference toggle, the live light, presets."""

import math

import numpy as np
import pytest

import bpy
import pytest

from bake_scenes import bake, cube, grid, render_exact_exr, transfer_of, vertex_positions_world
from world_scenes import environment_world, float_image

from shprt_addon.blender.scene.attributes import read_transfer
from shprt_addon.blender.scene.light_store import store_light, stored_light
from shprt_addon.blender.preview.live import refresh_light
from shprt_addon.blender.preview.material import preview_material, set_preview_mode, update_preview_light
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.core.codec.compression import CompressionSettings
from shprt_addon.core.sh.rotation import rotate_sh

pytestmark = pytest.mark.blender

SEGMENTS = 8              # a 9 x 9 vertex grid, one pixel per vertex
BASE = 0.8                # the preview material's default base colour
#: The render samples each pixel within 0.005 px of its centre (box filter of width
#: 0.01), where the surface value is the vertex's within |grad E| * 0.00125 scene
#: units; with float32 the pixel agrees with the vertex value to 2e-3 relative.
PIXEL_TOLERANCE = 2e-3


def sky_image():
    """A smooth, asymmetric environment (brighter towards +X+Z, tinted), 64 x 32."""
    w, h = 64, 32
    v = (np.arange(h) + 0.5) / h
    u = (np.arange(w) + 0.5) / w
    elevation = np.pi * (v[:, None] - 0.5)
    phi = np.pi - 2 * np.pi * u[None, :]
    x = np.cos(elevation) * np.cos(phi)
    z = np.sin(elevation) * np.ones_like(phi)
    base = 1.0 + 0.8 * x + 0.6 * z
    pixels = np.stack([base, 0.9 * base, 0.7 * base + 0.2, np.ones_like(base)], axis=-1)
    return float_image("sky", pixels.astype(np.float32))


def render_top_view(scene, tmp_path, size=2.0):
    """Render the scene from straight above, orthographic, one pixel centre on each grid vertex."""
    camera_data = bpy.data.cameras.new("top")
    camera_data.type = 'ORTHO'
    camera_data.ortho_scale = size * (SEGMENTS + 1) / SEGMENTS
    camera = bpy.data.objects.new("top", camera_data)
    camera.location = (0.0, 0.0, 5.0)
    scene.collection.objects.link(camera)
    scene.camera = camera
    return render_exact_exr(scene, tmp_path / "top.exr", SEGMENTS + 1, SEGMENTS + 1)[..., :3]


def vertex_pixels(rendered, positions, size=2.0):
    """The rendered value at each vertex's pixel (row 0 is the image's bottom, -Y)."""
    step = size / SEGMENTS
    cols = np.rint((positions[:, 0] + size / 2) / step).astype(int)
    rows = np.rint((positions[:, 1] + size / 2) / step).astype(int)
    return rendered[rows, cols]


def interior(positions, size=2.0):
    """Vertices off the grid's rim: a rim vertex's pixel centre lies on the mesh's edge, so
    part of its (tiny) footprint sees the world behind."""
    return np.all(np.abs(positions[:, :2]) < size / 2 - 1e-6, axis=1)


def baked_scene(scene, method="float"):
    ground = grid(scene, segments=SEGMENTS)
    block = cube(scene, size=0.6, location=(0.3, -0.2, 0.5))
    environment_world(scene, sky_image(), interpolation='Closest')
    light = project_world(scene, 3).coefficients
    store_light(scene, light)
    bake([ground, block], rays=64, compression=CompressionSettings(method), light=light)
    update_preview_light(light)
    ground.data.materials.append(preview_material())
    block.hide_render = True           # only the ground is looked at; it still shadowed the bake
    return ground, light


def expected_pixels(transfer, light):
    return transfer @ light[:9] / math.pi * BASE


def test_cycles_render_of_the_preview_equals_the_numpy_reconstruction(scene, tmp_path):
    """Each vertex's pixel is E/pi * base = (sum_k L_k T_k) / pi * 0.8, channel by channel."""
    ground, light = baked_scene(scene)
    positions = vertex_positions_world(ground)
    inner = interior(positions)
    rendered = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
    expected = expected_pixels(transfer_of(ground.data), light)[inner]
    assert expected.min() < 0.8 * expected.max()            # the cube's shadow is in the picture
    np.testing.assert_allclose(rendered, expected, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * expected.max())


def test_decoded_and_difference_modes(scene, tmp_path):
    """DECODED shows the quantized method's transfer; DIFFERENCE shows |decoded - float| x 10."""
    ground, light = baked_scene(scene, method="M4")
    positions = vertex_positions_world(ground)
    inner = interior(positions)
    floated = expected_pixels(transfer_of(ground.data), light)[inner]
    decoded = expected_pixels(read_transfer(ground.data, 3, prefix="SHPRT_D"), light)[inner]
    assert np.abs(decoded - floated).max() > 1e-3           # M4 really loses something here
    set_preview_mode('DECODED')
    got = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
    np.testing.assert_allclose(got, decoded, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * decoded.max())
    set_preview_mode('DIFFERENCE')
    got = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
    difference = np.abs(decoded - floated) * 10
    np.testing.assert_allclose(got, difference, atol=PIXEL_TOLERANCE * floated.max() * 10)
    set_preview_mode('FLOAT')


def test_live_light_follows_a_mapping_rotation_by_sh_rotation(scene):
    """Turning the world's Mapping node updates the stored light to the new world's projection,
    and equals the old light turned by the rotation's change (no new bake, no new projection)."""
    world = environment_world(scene, sky_image(), interpolation='Closest', rotation_deg=(0, 0, 0))
    scene.shprt.bands = 3
    store_light(scene, project_world(scene, 3).coefficients)
    before = stored_light(scene)
    mapping = next(n for n in world.node_tree.nodes if n.type == 'MAPPING')
    mapping.inputs['Rotation'].default_value = (0.0, 0.0, math.radians(90))
    assert refresh_light(scene)
    after = stored_light(scene)
    fresh = project_world(scene, 3).coefficients
    np.testing.assert_allclose(after, fresh, atol=1e-5 * np.abs(fresh).max())   # float32 storage
    # A feature the texture shows at direction f appears at R^T f: the light turns by R^T.
    c, s = 0.0, 1.0
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(after, rotate_sh(before, rz.T), atol=1e-5 * np.abs(fresh).max())


def test_presets_set_bands_rays_method_and_traversal(scene):
    bpy.ops.shprt.apply_preset(preset='MOBILE')
    assert (scene.shprt.rays, scene.shprt.method, scene.shprt.traversal) == (256, 'M4', 'WATERTIGHT')
    bpy.ops.shprt.apply_preset(preset='PREVIEW')
    assert (scene.shprt.rays, scene.shprt.method, scene.shprt.traversal) == (32, 'FLOAT', 'FAST')
    bpy.ops.shprt.apply_preset(preset='PRODUCTION')
    assert scene.shprt.traversal == 'WATERTIGHT'      # what ships is baked watertight again


def test_assign_preview_material_operator_keeps_the_base_colour(scene):
    """shprt.assign_preview gives a selected baked object with a material a preview material of that material's
    base colour, linked to the object (the mesh keeps its own material), and one with none the grey preview;
    the panel then names both; an unbaked selection cannot run it (poll)."""
    from shprt_addon.blender.preview.material import GROUP_NAME
    from shprt_addon.blender.ui.panel import objects_showing_bake
    ground = grid(scene, segments=4)
    block = cube(scene, size=0.6, location=(0.3, -0.2, 0.5))
    red = bpy.data.materials.new("red")
    red.use_nodes = True
    red.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.9, 0.1, 0.1, 1.0)
    block.data.materials.append(red)
    for obj in (ground, block):
        obj.select_set(True)
    assert not bpy.ops.shprt.assign_preview.poll()          # nothing baked yet
    scene.shprt.assign_preview = False
    bpy.ops.shprt.bake()
    assert objects_showing_bake(scene) == []
    assert bpy.ops.shprt.assign_preview() == {'FINISHED'}
    assert sorted(objects_showing_bake(scene)) == ["cube", "grid"]
    assert list(block.data.materials) == [red]                # the mesh's own material is untouched
    slot = block.material_slots[0]
    assert slot.link == 'OBJECT'
    group = next(n for n in slot.material.node_tree.nodes if n.type == 'GROUP' and n.node_tree.name == GROUP_NAME)
    assert tuple(group.inputs["Base Color"].default_value) == pytest.approx((0.9, 0.1, 0.1, 1.0))
    slot.link = 'DATA'                                        # the way back to the user's material
    assert block.material_slots[0].material is red


def test_a_panel_bake_shows_itself_on_objects_without_material(scene):
    """With 'Preview After Bake' on (the default), shprt.bake gives a baked object with no material the preview
    material and leaves one with a material alone; with it off, nothing is assigned."""
    from shprt_addon.blender.ui.panel import objects_showing_bake
    assert scene.shprt.assign_preview
    ground = grid(scene, segments=4)
    block = cube(scene, size=0.6, location=(0.3, -0.2, 0.5))
    block.data.materials.append(bpy.data.materials.new("own"))
    for obj in (ground, block):
        obj.select_set(True)
    bpy.ops.shprt.bake()
    assert objects_showing_bake(scene) == ["grid"]
    assert block.material_slots[0].material.name == "own"
    other = grid(scene, name="other", segments=2, location=(3, 0, 0))
    for obj in scene.objects:
        obj.select_set(obj is other)
    scene.shprt.assign_preview = False
    bpy.ops.shprt.bake()
    assert objects_showing_bake(scene) == ["grid"] and not other.material_slots


def _world_strength_edit(world, strength):
    """Change the world's Background strength the way the UI does, and let the depsgraph handlers run."""
    background = next(n for n in world.node_tree.nodes if n.type == 'BACKGROUND')
    background.inputs['Strength'].default_value = strength
    bpy.context.view_layer.update()


def test_live_light_follows_the_world_only_when_the_world_is_the_source(scene, tmp_path):
    """Light = HDRI File with Live Light on: editing the world's strength keeps the file's light and its name;
    with Light = World the same edit re-projects (the handler is alive: the test can fail both ways)."""
    from world_scenes import save_exr
    world = environment_world(scene, sky_image(), interpolation='Closest')
    path = str(tmp_path / "probe.exr")
    save_exr(bpy.data.images["sky"], path, scene)
    settings = scene.shprt
    settings.live_light, settings.light_source, settings.hdri_path = True, 'HDRI', path
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    from_file, origin = stored_light(scene), settings.light_origin
    assert "probe.exr" in origin
    _world_strength_edit(world, 0.25)
    np.testing.assert_array_equal(stored_light(scene), from_file)
    assert settings.light_origin == origin
    settings.light_source = 'WORLD'
    _world_strength_edit(world, 0.5)
    np.testing.assert_allclose(stored_light(scene), project_world(scene, 3).coefficients,
                               rtol=1e-5, atol=1e-6)
    assert stored_light(scene)[0, 0] < 0.75 * from_file[0, 0]


def test_editing_a_material_does_not_reproject_the_world(scene):
    """With Light = World and Live Light on, a material's node edit leaves the stored light as it is (a marker
    light that no projection gives); an edit of a node group inside the world re-projects."""
    world = environment_world(scene, sky_image(), interpolation='Closest')
    scene.shprt.live_light, scene.shprt.light_source = True, 'WORLD'
    bpy.context.view_layer.update()                 # the new world's own update, before the marker
    marker = np.full((9, 3), 0.125)
    store_light(scene, marker, "marker")
    material = bpy.data.materials.new("paint")
    material.use_nodes = True
    material.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 0.1
    bpy.context.view_layer.update()
    np.testing.assert_array_equal(stored_light(scene), marker)
    _world_strength_edit(world, 0.5)                # a world edit does (the handler is alive)
    assert not np.array_equal(stored_light(scene), marker)


def test_world_node_trees_include_nested_groups_and_no_material(scene):
    """The trees whose edits count as world edits: the world's own and the groups inside it (nested), never
    a material's tree or a group used only by a material."""
    from shprt_addon.blender.preview.live import world_node_trees
    world = environment_world(scene, sky_image(), interpolation='Closest')
    inner = bpy.data.node_groups.new("inner", 'ShaderNodeTree')
    outer = bpy.data.node_groups.new("outer", 'ShaderNodeTree')
    outer.nodes.new('ShaderNodeGroup').node_tree = inner
    world.node_tree.nodes.new('ShaderNodeGroup').node_tree = outer
    material_only = bpy.data.node_groups.new("material only", 'ShaderNodeTree')
    material = bpy.data.materials.new("paint")
    material.use_nodes = True
    material.node_tree.nodes.new('ShaderNodeGroup').node_tree = material_only
    assert world_node_trees(world) == {world.node_tree.name, "outer", "inner"}


def ringing_light(bands=5):
    """(bands**2, 3) light: a bright +Z lobe in red and green, and in blue a DC term too weak for its -Z
    lobe, so an open upward surface gets negative blue irradiance; small fixed terms in every band."""
    rng = np.random.default_rng(7)
    light = 0.15 * rng.standard_normal((bands * bands, 3))
    light[0] = (2.0, 2.0, 1.0)
    light[2] = (1.0, 1.0, -1.1)
    return light


def test_preview_shows_every_band_and_clamps_negative_irradiance(scene, tmp_path):
    """A 5-band bake under a light with terms in bands 3 and 4: each vertex's pixel is max(sum over all 25
    coefficients of L_k T_k, 0) / pi * base per channel, not the 3-band sum; where the blue irradiance is
    negative the pixel is 0, and the bake's negative_irradiance_share (report and mesh metadata) counts them."""
    from bake_scenes import transfer_of
    ground = grid(scene, segments=SEGMENTS)
    block = cube(scene, size=0.6, location=(0.3, -0.2, 0.5))
    light = ringing_light(5)
    store_light(scene, light)
    result = bake([ground, block], bands=5, rays=64, light=light)
    update_preview_light(light)
    ground.data.materials.append(preview_material())
    block.hide_render = True
    positions = vertex_positions_world(ground)
    inner = interior(positions)
    rendered = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
    transfer = transfer_of(ground.data, bands=5)
    irradiance = transfer @ light
    expected = np.maximum(irradiance, 0.0)[inner] / math.pi * BASE
    three_bands = np.maximum(transfer[:, :9] @ light[:9], 0.0)[inner] / math.pi * BASE
    scale = expected.max()
    assert np.abs(three_bands - expected).max() > 20 * PIXEL_TOLERANCE * scale   # the upper bands matter here
    assert np.any(irradiance[inner] < 0) and np.any(irradiance[inner] > 0)
    np.testing.assert_allclose(rendered, expected, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * scale)
    share = float(np.mean(np.any(irradiance < 0, axis=1)))
    assert 0 < share < 1
    report = {o["name"]: o for o in (r.as_report() for r in result.objects)}
    assert report["grid"]["negative_irradiance_share"] == pytest.approx(share)
    assert ground.data["shprt"]["negative_irradiance_share"] == pytest.approx(share)


def test_panel_shows_the_negative_irradiance_share(scene):
    """The panel's object box names the share of elements with negative irradiance under the bake's light."""
    from test_panel_draw import draw
    ground = grid(scene, segments=4)
    bake([ground], bands=3, rays=16, light=ringing_light(3))
    bpy.context.view_layer.objects.active = ground
    share = ground.data["shprt"]["negative_irradiance_share"]
    assert share > 0
    assert any(text.startswith(f"Negative irradiance at {100 * share:.1f}%") for text in draw(bpy.context).labels)

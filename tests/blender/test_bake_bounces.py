"""Diffuse bounces on the Blender side: attributes, materials, bad input, and Cycles' full diffuse light.

The proof (issue 14): a band-limited world (validation_scenes.SH_WORLD, an exactly
9-coefficient image), coloured Diffuse BSDF surfaces, and shprt's E_c / pi = sum_k L_k,c
T_k,c / pi from SHPRT_TR*/TG*/TB* against Cycles' DIFFUSE bake with DIRECT + INDIRECT, no
COLOR, N diffuse bounces (bounce_scenes.full_diffuse_settings: N means the same on both
sides, docs/NOTES-bounces.md). Equal within the two renderers' noise, per channel.
"""

import json
import math

import bpy
import numpy as np
import pytest

import validation_scenes as vs
from bake_scenes import bake, grid, transfer_of, uv_sphere
from bounce_scenes import (coloured_box, cycles_full_diffuse, diffuse_material, full_diffuse_settings,
                           mesh_on_coloured_plane)
from world_scenes import environment_world, float_image
from shprt_addon.blender.scene.attributes import read_rgb_transfer
from shprt_addon.blender.scene.materials import FALLBACK_ALBEDO
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.core.bake.bounces import BounceSettings

pytestmark = pytest.mark.blender

CYCLES_SAMPLES = 256
SHPRT_RAYS = 512
#: Per-vertex standard deviation of Cycles' full diffuse E / pi times sqrt(samples), as a fraction
#: of the mean: measured from two seeds on the box scene at 256 spp, 0.035 on the ball and 0.031
#: on the floor at N = 1 (0.033, 0.031 at N = 3), x 16 = 0.56; with 15% to spare.
CYCLES_NOISE = 0.65
#: The same for shprt times sqrt(rays): 0.009 at 512 rays on the box (x 22.6 = 0.20).
SHPRT_NOISE = 0.24
#: RMS of V differences is within a few % of sigma; 25% covers the noise constants themselves.
RMS_SPREAD = 1.25
#: A mean over V vertices: its standard error is sigma / sqrt(V) for independent vertices;
#: both renderers' errors are correlated between neighbours (shared hit surfaces), so 6 of them.
BIAS_STANDARD_ERRORS = 6.0
#: The gather reads a hit surface's irradiance interpolated linearly between its vertices, where
#: Cycles shades the hit point itself: a bias that falls with the hit surfaces' spacing (on the
#: ball: +0.8% with 8 segments to the walls and floor, +0.3% with 24). Allowed on both sides.
INTERPOLATION_ALLOWANCE = 0.006
#: On the white object, the direct light alone must miss the bias tolerance by this factor (one
#: bounce fewer is printed too, but from N = 2 on a bounce can be below the noise).
DISCRIMINATION = 4.0


def sh_world_light(scene):
    environment_world(scene, float_image("sh_world", vs.sh_world_pixels()), interpolation='Closest')
    light = project_world(scene, 3)
    assert light.method == 'image', light.notes
    return light.coefficients


def rgb_irradiance(obj, light):
    """(v, 3) E_c / pi from the RGB transfer attributes."""
    return np.einsum("ekc,kc->ec", read_rgb_transfer(obj.data, 3), light) / math.pi


def direct_irradiance(obj, light):
    return transfer_of(obj.data).astype(np.float64) @ light / math.pi


def check_bounces_against_cycles(objects, light, bounces, record_property, label):
    scene = bpy.context.scene
    result = bake(objects, rays=SHPRT_RAYS, bounces=BounceSettings(bounces))
    assert result.bounces_done == bounces
    ours = [rgb_irradiance(o, light) for o in objects]
    direct = fewer = [direct_irradiance(o, light) for o in objects]
    if bounces > 1:
        bake(objects, rays=SHPRT_RAYS, bounces=BounceSettings(bounces - 1))
        fewer = [rgb_irradiance(o, light) for o in objects]
    full_diffuse_settings(scene, CYCLES_SAMPLES, bounces)
    oracle = cycles_full_diffuse(scene, objects)
    sigma = math.sqrt(CYCLES_NOISE ** 2 / CYCLES_SAMPLES + SHPRT_NOISE ** 2 / SHPRT_RAYS)
    for obj, mine, theirs, short, alone in zip(objects, ours, oracle, fewer, direct):
        vertices = theirs.shape[0]
        figures = vs.compare(mine, theirs)
        bias_tolerance = BIAS_STANDARD_ERRORS * sigma / math.sqrt(vertices) + INTERPOLATION_ALLOWANCE
        channel_bias = (mine - theirs).mean(axis=0) / theirs.mean(axis=0)
        short_bias = (short - theirs).mean(axis=0) / theirs.mean(axis=0)
        direct_bias = (alone - theirs).mean(axis=0) / theirs.mean(axis=0)
        print(f"{label} N={bounces} {obj.name}: {vertices} vertices, RMS {100 * figures['rms']:.2f}% "
              f"(tolerance {100 * RMS_SPREAD * sigma:.2f}%), bias R,G,B {np.round(100 * channel_bias, 2)}% "
              f"(tolerance {100 * bias_tolerance:.2f}%), with N-1 bounces {np.round(100 * short_bias, 2)}%")
        record_property(f"{label}_N{bounces}_{obj.name}_bias_percent", (100 * channel_bias).tolist())
        record_property(f"{label}_N{bounces}_{obj.name}_rms_percent", 100 * figures["rms"])
        assert figures["rms"] <= RMS_SPREAD * sigma
        assert np.all(np.abs(channel_bias) <= bias_tolerance)
        if obj is objects[0]:       # the white object; a plane under it gets little bounced light
            assert np.max(np.abs(direct_bias)) > DISCRIMINATION * bias_tolerance, "the direct light alone passes"
    return ours, oracle


@pytest.mark.parametrize("bounces", [1, pytest.param(2, marks=pytest.mark.slow),
                                     pytest.param(3, marks=pytest.mark.slow)])
def test_box_with_red_and_green_walls_agrees_with_cycles(scene, record_property, bounces):
    """A white ball and floor in an open box with a red wall (facing in), a green wall (facing out:
    its back is what the box sees) and a white back wall: E_c / pi per channel within the noise of
    Cycles' full diffuse bake with the same bounces; the colour bleeds onto the ball's sides with
    the right hue, as in Cycles."""
    light = sh_world_light(scene)
    ball, floor, _walls = coloured_box(scene, segments=24)
    (ours_ball, _), (cycles_ball, _) = check_bounces_against_cycles([ball, floor], light, bounces,
                                                                     record_property, "box")
    # Colour bleeding: the bounce against the same bake with every surface white (--albedo), whose
    # colour is the world's alone; per channel, their ratio is the hue the surfaces add.
    direct = direct_irradiance(ball, light)
    bake([ball, floor], rays=SHPRT_RAYS, bounces=BounceSettings(bounces), albedo=(0.8, 0.8, 0.8))
    hue = (ours_ball - direct) / (rgb_irradiance(ball, light) - direct)
    x = np.array([v.co.x for v in ball.data.vertices]) + ball.location.x
    red, green = hue[x < -0.25].mean(axis=0), hue[x > 0.25].mean(axis=0)   # red wall at -X, green at +X
    print(f"hue of the bounce, red side {np.round(red, 3)}, green side {np.round(green, 3)}")
    assert red[0] > 1.2 * red[1] and red[0] > 1.2 * red[2]
    assert green[1] > 1.2 * green[0] and green[1] > 1.2 * green[2]


@pytest.mark.slow
@pytest.mark.parametrize("bounces", [1, 2, 3])
def test_ball_on_an_orange_plane_agrees_with_cycles(scene, record_property, bounces):
    """A white ball just above an orange (0.75, 0.3, 0.15) plane: per channel as above."""
    light = sh_world_light(scene)
    ball, plane = mesh_on_coloured_plane(scene, segments=24)
    check_bounces_against_cycles([ball, plane], light, bounces, record_property, "plane")


def small_scene(scene):
    plane = grid(scene, "plane", segments=4, size=4.0)
    ball = uv_sphere(scene, "ball", segments=12, rings=6, radius=0.5, location=(0, 0, 0.6))
    return ball, plane


def test_rgb_attributes_hold_the_total_and_t_stays_the_direct(scene):
    ball, plane = small_scene(scene)
    plane.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    bake([ball], rays=64)
    direct = transfer_of(ball.data).copy()
    assert "SHPRT_TR0" not in ball.data.attributes                  # no bounces: no RGB
    result = bake([ball], rays=64, bounces=BounceSettings(2))
    assert np.array_equal(transfer_of(ball.data), direct)           # T and AO: the shadowed direct
    names = {a.name: (a.data_type, a.domain) for a in ball.data.attributes}
    for prefix in ("SHPRT_TR", "SHPRT_TG", "SHPRT_TB"):
        for j in range(3):
            assert names[f"{prefix}{j}"] == ('FLOAT_COLOR', 'POINT')
    rgb = read_rgb_transfer(ball.data, 3)
    bounce = rgb[:, 0, :] - direct[:, :1]
    assert np.all(bounce >= -1e-6) and bounce[:, 0].mean() > 3 * bounce[:, 1].mean()   # red from below
    report = result.objects[0].as_report()
    assert len(report["energy_per_bounce"]) == 3 and len(report["bounce_share"]) == 3
    assert abs(sum(s[0] for s in report["bounce_share"]) - 1.0) < 1e-9
    assert ball.data["shprt"]["bounces"] == 2


def test_albedo_override_and_zero_albedo_give_the_direct_transfer(scene):
    ball, _plane = small_scene(scene)
    bake([ball], rays=64, bounces=BounceSettings(2), albedo=(0.0, 0.0, 0.0))
    direct = transfer_of(ball.data).astype(np.float64)
    rgb = read_rgb_transfer(ball.data, 3)
    for c in range(3):
        assert np.array_equal(rgb[:, :, c], direct)


def material_with(name, build):
    material = bpy.data.materials.new(name)
    tree = material.node_tree
    if tree is None:
        material.use_nodes = True
        tree = material.node_tree
    bsdf = tree.nodes.get("Principled BSDF")
    build(tree, bsdf)
    return material


def bounce_colour(scene, material, ball, plane):
    plane.data.materials.clear()
    plane.data.materials.append(material)
    result = bake([ball], rays=64, bounces=BounceSettings(1))
    rgb = read_rgb_transfer(ball.data, 3)[:, 0, :] - transfer_of(ball.data)[:, :1]
    return rgb.sum(axis=0), result.notes


def test_materials_colour_the_bounce(scene):
    """Principled Base Color, an image texture and a colour attribute each give the bounce their hue;
    a procedural colour falls back to FALLBACK_ALBEDO with a note naming the material."""
    ball, plane = small_scene(scene)

    def constant(tree, bsdf):
        bsdf.inputs["Base Color"].default_value = (0.1, 0.8, 0.1, 1)
    green, notes = bounce_colour(scene, material_with("green", constant), ball, plane)
    assert green[1] > 3 * green[0] and not notes

    image = float_image("blue", np.tile([0.1, 0.1, 0.9], (4, 4, 1)))
    plane.data.uv_layers.new(name="UVMap")

    def textured(tree, bsdf):
        node = tree.nodes.new("ShaderNodeTexImage")
        node.image = image
        tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    blue, notes = bounce_colour(scene, material_with("blue", textured), ball, plane)
    assert blue[2] > 3 * blue[0] and not notes

    colours = plane.data.color_attributes.new("paint", 'FLOAT_COLOR', 'POINT')
    colours.data.foreach_set("color", np.tile([0.9, 0.1, 0.1, 1.0], len(plane.data.vertices)).astype(np.float32))

    def painted(tree, bsdf):
        node = tree.nodes.new("ShaderNodeVertexColor")
        node.layer_name = "paint"
        tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    red, notes = bounce_colour(scene, material_with("painted", painted), ball, plane)
    assert red[0] > 3 * red[1] and not notes

    def procedural(tree, bsdf):
        node = tree.nodes.new("ShaderNodeTexNoise")
        tree.links.new(node.outputs["Color"], bsdf.inputs["Base Color"])
    grey, notes = bounce_colour(scene, material_with("noisy", procedural), ball, plane)
    assert any("material 'noisy'" in n and str(FALLBACK_ALBEDO) in n for n in notes), notes
    assert np.allclose(grey / grey.mean(), 1.0, atol=1e-9)

    def too_bright(tree, bsdf):
        bsdf.inputs["Base Color"].default_value = (3.0, 0.5, 0.5, 1)
    _, notes = bounce_colour(scene, material_with("hot", too_bright), ball, plane)
    assert any("material 'hot'" in n and "clamped" in n for n in notes), notes


@pytest.fixture
def saved_scene(scene, tmp_path):
    ball, plane = small_scene(scene)
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


@pytest.mark.parametrize("flags, message", [
    (["--bounces", "-1"], "--bounces must be 0 or more"),
    (["--bounces", "1", "--albedo", "1.5,0,0"], "--albedo must be three numbers from 0 to 1"),
    (["--bounces", "1", "--albedo", "0.5,0.5"], "--albedo must be three numbers"),
    (["--albedo", "0.5,0.5,0.5"], "--albedo needs --bounces"),
    (["--bounces", "1", "--bounce-tolerance", "-0.5"], "tolerance"),
    (["--bounce-tolerance", "0.5"], "--bounce-tolerance needs --bounces"),       # was silently ignored
])
def test_cli_refuses_bad_bounce_settings(saved_scene, tmp_path, cli, flags, message):
    run = cli("bake", saved_scene, "--report", tmp_path / "r.json", *flags)
    assert run.returncode == 2, run.stderr
    assert message in run.stderr and run.stderr.strip().count("\n") == 0
    assert not (tmp_path / "r.json").exists()


def test_cli_bakes_bounces_and_reports_them(saved_scene, tmp_path, cli):
    report = tmp_path / "r.json"
    run = cli("bake", saved_scene, "--objects", "ball", "--rays", "32", "--bounces", "3",
              "--bounce-tolerance", "0.5", "--albedo", "0.5,0.5,0.5", "--report", report,
              "--save", tmp_path / "out.blend")
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    assert data["bounces"] == 3 and 1 <= data["bounces_done"] <= 3 and data["albedo"] == [0.5, 0.5, 0.5]
    assert data["bounces_stopped_early"] == (data["bounces_done"] < 3)
    energy = data["objects"][0]["energy_per_bounce"]
    assert len(energy) == data["bounces_done"] + 1 and energy[1][0] < energy[0][0]


def test_gltf_export_writes_the_rgb_transfer(scene, gltf_hooks, tmp_path):
    """_SHPRT_TR0.., _SHPRT_TG0.., _SHPRT_TB0.. as FLOAT VEC3 beside _SHPRT_T*; the rotation into
    glTF's frame leaves T_0 alone, so each channel's DC term is the attribute's."""
    from gltf_files import Glb, export_gltf
    ball, plane = small_scene(scene)
    plane.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    bake([ball], rays=32, bounces=BounceSettings(1))
    rgb = read_rgb_transfer(ball.data, 3)
    path = tmp_path / "rgb.glb"
    assert export_gltf(path) == {'FINISHED'}
    glb = Glb(path)
    extras = glb.shprt_extras(ball.data.name)
    assert extras["rgb_transfer"] is True and extras["bounces"] == 1
    attributes = glb.primitive(ball.data.name)["attributes"]
    for prefix, c in (("TR", 0), ("TG", 1), ("TB", 2)):
        for j in range(3):
            info = glb.accessor_info(attributes[f"_SHPRT_{prefix}{j}"])
            assert (info["componentType"], info["type"]) == (5126, "VEC3")
        dc = glb.attribute(ball.data.name, f"_SHPRT_{prefix}0")[:, 0]
        assert np.isclose(np.sort(dc), np.sort(rgb[:, 0, c]), rtol=1e-6, atol=1e-6).all()
    assert "_SHPRT_T0" in attributes


def test_preview_shows_the_rgb_transfer(scene, tmp_path):
    """A ground baked with bounces beside a red block: the preview's pixels are E_c / pi * base from
    SHPRT_TR/TG/TB (the red bleeds in), not the direct transfer's."""
    from test_preview import BASE, PIXEL_TOLERANCE, interior, render_top_view, sky_image, vertex_pixels
    from bake_scenes import cube, vertex_positions_world
    from shprt_addon.blender.preview.material import preview_material, update_preview_light
    from shprt_addon.blender.scene.light_store import store_light
    ground = grid(scene, segments=8)
    block = cube(scene, size=0.6, location=(0.3, -0.2, 0.5))
    block.data.materials.append(diffuse_material("red", (0.9, 0.05, 0.05)))
    environment_world(scene, sky_image(), interpolation='Closest')
    light = project_world(scene, 3).coefficients
    store_light(scene, light)
    bake([ground], rays=64, bounces=BounceSettings(1))
    update_preview_light(light)
    ground.data.materials.append(preview_material())
    block.hide_render = True
    positions = vertex_positions_world(ground)
    inner = interior(positions)
    rendered = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
    expected = np.maximum(rgb_irradiance(ground, light), 0)[inner] * BASE
    direct = np.maximum(direct_irradiance(ground, light), 0)[inner] * BASE
    assert np.abs(expected - direct).max() > 20 * PIXEL_TOLERANCE * expected.max()   # the bounce shows
    np.testing.assert_allclose(rendered, expected, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * expected.max())


def test_bake_operator_gathers_the_panel_bounces_and_presets_set_them(scene):
    ball, plane = small_scene(scene)
    bpy.ops.shprt.apply_preset(preset='FINAL')
    assert scene.shprt.bounces == 3
    bpy.ops.shprt.apply_preset(preset='PREVIEW')
    assert scene.shprt.bounces == 0
    scene.shprt.rays, scene.shprt.bounces = 32, 1
    for obj in scene.objects:
        obj.select_set(obj == ball)
    bpy.context.view_layer.objects.active = ball
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "SHPRT_TR0" in ball.data.attributes and ball.data["shprt"]["bounces_done"] == 1
    scene.shprt.bounces = 0
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert "SHPRT_TR0" not in ball.data.attributes                  # a bake replaces every SHPRT_ attribute


def test_a_cancelled_bounce_bake_leaves_the_previous_attributes(scene):
    from bake_scenes import snapshot
    from shprt_addon.core.bake.transfer import BakeCancelled
    ball, _plane = small_scene(scene)
    bake([ball], rays=32)
    before = snapshot(ball.data)
    calls = [0]

    def cancel_later():
        calls[0] += 1
        return calls[0] > 3              # after the direct pass has begun
    with pytest.raises(BakeCancelled):
        bake([ball], rays=32, bounces=BounceSettings(3), should_cancel=cancel_later)
    after = snapshot(ball.data)
    assert before == after
    assert "SHPRT_TR0" not in ball.data.attributes

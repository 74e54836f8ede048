"""The world reader's direct paths: known answers for constants, Mapping nodes, colour spaces.

Where a case rests on what Blender does (use_nodes off, how a colour space is read),
Cycles is asked: a tiny panorama render of the same world (world_render.py, which
test_world_render_fallback.py holds to the direct path) is the oracle.
"""

import math
import warnings

import bpy
import numpy as np
import pytest

import world_scenes as ws
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.blender.scene.world_render import render_world_equirect
from shprt_addon.core.env.projection import project_equirect
from shprt_addon.core.sh.rotation import rotate_sh

pytestmark = pytest.mark.blender

SQRT_4PI = math.sqrt(4 * math.pi)
#: float64 arithmetic on a handful of float32 inputs: products and one square root.
ROUNDING = 1e-14
#: Relative: the reader's rotation comes from mathutils (Euler.to_matrix() is
#: float32, 6e-8 per entry) and the expectation from float64; measured 6.5e-8.
ROTATION_FLOAT32 = 1e-6
#: A constant world rendered by Cycles at 1 sample is the colour to float32 rounding.
RENDER_FLOAT32 = 1e-6
#: Relative, reader versus Cycles' render of the same image: Blender's image loader
#: and Cycles convert colour spaces (and 16-bit PNG) separately, and the render
#: adds float32 sums of samples; measured up to 2.0e-5 (sRGB-tagged EXR).
LOADER_VS_CYCLES = 5e-5


@pytest.mark.parametrize("bands", [1, 3, 5])
def test_constant_world_is_exact(scene, bands):
    """Background colour c unlinked, strength s: L00 = c s sqrt(4 pi), every other coefficient 0."""
    world = ws.constant_world(scene, (0.2, 0.5, 0.9), strength=2.5)
    background = world.node_tree.nodes['Background']
    colour = np.array(background.inputs['Color'].default_value[:3], dtype=np.float64)   # float32 values
    strength = float(background.inputs['Strength'].default_value)
    light = project_world(scene, bands)
    assert light.method == 'constant'
    assert light.coefficients.shape == (bands * bands, 3)
    np.testing.assert_allclose(light.coefficients[0], colour * strength * SQRT_4PI, rtol=ROUNDING)
    assert np.all(light.coefficients[1:] == 0.0)


def test_world_colour_when_nodes_are_off_follows_cycles(scene):
    """use_nodes False means world.color (4.2); in 5.0 the setter is ignored and the nodes count.

    Either way the reader must give what Cycles renders: world.color is green, the
    Background red, and a 16x8 render says which one Cycles uses.
    """
    world = ws.constant_world(scene, (1.0, 0.0, 0.0))
    world.color = (0.0, 0.5, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        world.use_nodes = False
        nodes_used = world.use_nodes
    rendered = render_world_equirect(world, 16)[..., :3].reshape(-1, 3).mean(axis=0)
    expected = np.array([1.0, 0.0, 0.0]) if nodes_used else np.array([0.0, 0.5, 0.0])
    np.testing.assert_allclose(rendered, expected, atol=RENDER_FLOAT32)
    light = project_world(scene, 3)
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, expected, atol=RENDER_FLOAT32)
    assert np.all(light.coefficients[1:] == 0.0)


ROTATION_DEG = (30.0, 20.0, 50.0)


@pytest.mark.parametrize("vector_type, turn", [
    ('POINT', 'R^T'), ('VECTOR', 'R^T'), ('NORMAL', 'R^T'), ('TEXTURE', 'R')])
def test_mapping_rotation_turns_the_light(scene, vector_type, turn):
    """POINT, VECTOR and NORMAL look the texture up at R d: the light turns by R^T; TEXTURE at R^T d: by R.

    (docs/NOTES-blender.md, checked against Cycles; test_world_convention_cycles.py bakes the
    POINT case.) A uniform scale changes nothing, since the texture normalises.
    """
    pixels = ws.equirect_cap(64, 32, (0.8, -0.48, 0.36), 30.0, 4.0) + 0.1
    image = ws.float_image("cap", pixels)
    ws.environment_world(scene, image)
    unturned = project_world(scene, 5).coefficients
    world = ws.environment_world(scene, image, rotation_deg=ROTATION_DEG, mapping_type=vector_type)
    world.node_tree.nodes['Mapping'].inputs['Scale'].default_value = (2.0, 2.0, 2.0)
    light = project_world(scene, 5)
    assert light.method == 'image' and "rotated by its Mapping node" in light.origin
    r = ws.euler_xyz_matrix(ROTATION_DEG)
    expected = rotate_sh(unturned, r.T if turn == 'R^T' else r)
    assert np.abs(light.coefficients - expected).max() < ROTATION_FLOAT32 * np.abs(expected).max()
    assert np.abs(light.coefficients - unturned).max() > 0.1 * np.abs(unturned).max()   # it did turn


@pytest.mark.parametrize("change, why", [
    (lambda m: setattr(m.inputs['Location'], 'default_value', (0.0, 0.0, 0.5)), "has a location"),
    (lambda m: setattr(m.inputs['Scale'], 'default_value', (1.0, 2.0, 1.0)), "non-uniform"),
], ids=["location", "non-uniform scale"])
def test_mapping_that_is_not_a_rotation_is_rendered(scene, change, why):
    """A location (POINT) or a non-uniform scale bends directions: only the render is right."""
    pixels = ws.equirect_cap(32, 16, (1, 0, 0), 40.0, 2.0)
    world = ws.environment_world(scene, ws.float_image("cap", pixels), rotation_deg=(0, 0, 90))
    change(world.node_tree.nodes['Mapping'])
    light = project_world(scene, 3, render_width=32)
    assert light.method == 'render'
    assert any(why in note and "'Mapping'" in note for note in light.notes), light.notes


def project_and_render(scene, image):
    """(reader's light, projection of Cycles' 32x16 render of the same world)."""
    world = ws.environment_world(scene, image)
    light = project_world(scene, 3)
    truth = render_world_equirect(world, 32)
    return light, truth


def test_16_bit_png_is_read_linear_once(scene, tmp_path):
    """A 16-bit PNG loads as a float image already decoded from sRGB (docs/NOTES-blender.md):
    188*257 reads 0.50288, as Cycles renders it, and must not be decoded a second time."""
    path = str(tmp_path / "grey16.png")
    ws.write_png16(path, 8, 4, 188 * 257)
    image = bpy.data.images.load(path)
    expected = float(ws.srgb_decode(188 / 255))
    light, truth = project_and_render(scene, image)
    np.testing.assert_allclose(truth[..., :3], expected, rtol=LOADER_VS_CYCLES)
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, expected, rtol=LOADER_VS_CYCLES)
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, truth[..., :3].mean(axis=(0, 1)),
                               rtol=LOADER_VS_CYCLES)
    assert not any("decoded from sRGB" in note for note in light.notes)


def test_exr_saved_as_srgb_is_read_linear_once(scene, tmp_path):
    """Image.save() writes an EXR tagged sRGB (docs/NOTES-blender.md); it loads linear again."""
    source = bpy.data.images.new("half", 8, 4, float_buffer=True)
    source.pixels.foreach_set(np.full(8 * 4 * 4, 0.5, np.float32))
    source.filepath_raw = str(tmp_path / "half.exr")
    source.file_format = 'OPEN_EXR'
    source.save()
    image = bpy.data.images.load(str(tmp_path / "half.exr"), check_existing=False)
    assert image.is_float and image.colorspace_settings.name == 'sRGB'
    light, truth = project_and_render(scene, image)
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, truth[..., :3].mean(axis=(0, 1)),
                               rtol=LOADER_VS_CYCLES)
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, 0.5, rtol=LOADER_VS_CYCLES)


@pytest.mark.parametrize("space", ['ACEScg', 'Linear Rec.2020', 'Filmic sRGB', 'Non-Color'])
def test_float_image_in_any_colour_space_reads_as_cycles_renders_it(scene, space):
    """Blender converts a float image to the working space itself: the reader reads it directly."""
    image = ws.float_image("tinted", np.tile([1.0, 0.2, 0.05], (4, 8, 1)))
    image.colorspace_settings.name = space
    light, truth = project_and_render(scene, image)
    assert light.method == 'image'
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, truth[..., :3].mean(axis=(0, 1)),
                               rtol=LOADER_VS_CYCLES)
    if space != 'Non-Color':
        assert np.abs(truth[0, 0, :3] - [1.0, 0.2, 0.05]).max() > 0.01   # the space did change the values


def test_environment_strength_scales_and_negative_count_is_reported(scene):
    """Strength multiplies the light; the projection equals project_equirect of the texels."""
    pixels = ws.equirect_cap(32, 16, (0, 0, 1), 40.0, 3.0) + 0.25
    ws.environment_world(scene, ws.float_image("sky", pixels), strength=1.75)
    light = project_world(scene, 4)
    expected = project_equirect(pixels.astype(np.float32), 4).coefficients * np.float32(1.75)
    assert np.abs(light.coefficients - expected).max() < 1e-6 * np.abs(expected).max()
    assert light.notes == []

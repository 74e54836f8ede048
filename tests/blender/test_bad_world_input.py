"""Bad and borderline world input: each refused in one line that names the thing, or repaired and counted.

The reader raises WorldError (a ValueError) with a one-line message naming the
scene, world, node or image; repairs it makes (clamping, decoding) come back as
notes on the light. Borderline images that are valid (1x1, 2x1) project exactly.
"""

import math
import os

import bpy
import numpy as np
import pytest

import world_scenes as ws
from shprt_addon.blender.scene.world_reader import WorldError, project_hdri_file, project_world
from shprt_addon.core.env.projection import project_equirect
from shprt_addon.core.png_writer import write_png

pytestmark = pytest.mark.blender

SQRT_4PI = math.sqrt(4 * math.pi)
#: The exact texel integrals of a constant or half-and-half image: float64 rounding.
ROUNDING = 1e-13
#: An 8-bit value decoded in float32 (image_pixels.srgb_to_linear) against float64.
FLOAT32 = 1e-6
#: sRGB byte 128 decoded: ((128/255 + 0.055) / 1.055) ** 2.4.
SRGB_128_LINEAR = 0.21586050011389926


def image_world(scene, pixels, name="sky"):
    image = ws.float_image(name, pixels)
    return ws.environment_world(scene, image), image


# --------------------------------------------------------------------------- texel values

@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["NaN", "Inf", "-Inf"])
def test_non_finite_texel_is_refused_naming_the_image(scene, bad):
    pixels = np.ones((16, 32, 3))
    pixels[5, 7, 1] = bad
    image_world(scene, pixels, name="broken.exr")
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, "image 'broken.exr'", "1 texel channel(s) are NaN or Inf",
                              "row 5")


def test_negative_texels_are_clamped_and_counted(scene):
    """Three negative channels: clamped to 0, counted in a note, light = projection of the clamped image."""
    pixels = np.ones((16, 32, 3))
    pixels[0, 0] = [-1e-3, 0.5, 0.5]
    pixels[15, 31, :2] = -4.0
    image_world(scene, pixels, name="lossy.exr")
    light = project_world(scene, 3)
    assert light.notes == ["image 'lossy.exr': 3 negative texel channel(s) clamped to 0"]
    expected = project_equirect(np.maximum(pixels, 0.0), 3).coefficients
    assert np.abs(light.coefficients - expected).max() < ROUNDING * np.abs(expected).max()


# --------------------------------------------------------------------------- tiny images

def test_one_texel_image_is_an_exact_constant(scene):
    """1x1: the one texel is the whole sphere: L00 = c sqrt(4 pi), every other coefficient 0."""
    colour = np.array([0.5, 2.0, 0.125])           # exact in float32
    image_world(scene, colour.reshape(1, 1, 3))
    light = project_world(scene, 5)
    np.testing.assert_allclose(light.coefficients[0], colour * SQRT_4PI, rtol=ROUNDING)
    assert np.abs(light.coefficients[1:]).max() < ROUNDING


def test_two_texel_image_is_two_exact_hemispheres(scene):
    """2x1: column 0 is the +Y hemisphere, column 1 the -Y one.

    L00 = sqrt(pi)(a + b), L1-1 = Y1 pi (a - b) (the hemisphere's first moment is pi),
    every other 3-band coefficient 0. (test_world_convention_cycles.py bakes it.)
    """
    a, b = np.array([1.0, 0.5, 0.25]), np.array([0.25, 0.5, 2.0])
    image_world(scene, np.stack([a, b]).reshape(1, 2, 3))
    light = project_world(scene, 3)
    expected = np.zeros((9, 3))
    expected[0] = math.sqrt(math.pi) * (a + b)
    expected[1] = math.sqrt(3 / (4 * math.pi)) * math.pi * (a - b)
    assert np.abs(light.coefficients - expected).max() < ROUNDING


# --------------------------------------------------------------------------- 8-bit images

def write_grey_png(path, byte=128, size=(8, 4)):
    write_png(path, np.full((size[1], size[0], 3), byte, np.uint8))


def check_srgb_128_light(light):
    np.testing.assert_allclose(light.coefficients[0] / SQRT_4PI, SRGB_128_LINEAR, rtol=FLOAT32)
    assert np.abs(light.coefficients[1:]).max() < FLOAT32
    assert any("decoded from sRGB to linear" in note for note in light.notes), light.notes
    assert any("8-bit image" in note and "HDR" in note for note in light.notes), light.notes


def test_8_bit_srgb_png_world_is_decoded_with_a_note(scene, tmp_path):
    """An 8-bit PNG reads as the sRGB bytes / 255: byte 128 must project to linear 0.21586."""
    path = str(tmp_path / "grey.png")
    write_grey_png(path)
    image = bpy.data.images.load(path)
    assert not image.is_float and image.colorspace_settings.name == 'sRGB'
    ws.environment_world(scene, image)
    check_srgb_128_light(project_world(scene, 3))


def test_8_bit_srgb_png_file_is_decoded_with_a_note(scene, tmp_path):
    path = str(tmp_path / "grey.png")
    write_grey_png(path)
    check_srgb_128_light(project_hdri_file(path, 3))


# --------------------------------------------------------------------------- missing files

def test_image_whose_file_is_gone_is_named(scene, tmp_path):
    """An image datablock loaded (lazily) from a file that is then deleted."""
    path = str(tmp_path / "gone.exr")
    source = ws.float_image("source", np.ones((4, 8, 3)), pack=False)
    ws.save_exr(source, path, scene)
    image = bpy.data.images.load(path, check_existing=False)
    os.remove(path)
    ws.environment_world(scene, image)
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, "image 'gone.exr'", "gone.exr' not found")


def test_image_datablock_pointing_nowhere_is_named(scene, tmp_path):
    image = bpy.data.images.new("nowhere", 4, 2, float_buffer=True)
    image.source = 'FILE'
    image.filepath = str(tmp_path / "never_written.hdr")
    ws.environment_world(scene, image)
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, "image 'nowhere'", "never_written.hdr' not found")


def test_missing_hdri_file_is_named(scene, tmp_path):
    path = str(tmp_path / "no_such.exr")
    with pytest.raises(WorldError) as caught:
        project_hdri_file(path, 3)
    ws.assert_one_line_naming(caught.value, f"image file '{path}' not found")


def test_unreadable_hdri_file_is_named(scene, tmp_path):
    path = str(tmp_path / "text.exr")
    with open(path, "w") as f:
        f.write("not an image\n")
    with pytest.raises(WorldError) as caught:
        project_hdri_file(path, 3)
    ws.assert_one_line_naming(caught.value, path)


# --------------------------------------------------------------------------- broken graphs

def test_no_world_is_named(scene):
    assert scene.world is None
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, f"scene '{scene.name}' has no world")


def test_world_with_no_nodes_is_named(scene):
    world = ws.new_world(scene, "Bare")
    assert len(world.node_tree.nodes) == 0
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, "world 'Bare'", "no World Output node")


def test_world_without_output_node_is_named(scene):
    world = ws.constant_world(scene, (1.0, 1.0, 1.0))
    world.node_tree.nodes.remove(world.node_tree.nodes['World Output'])
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, f"world '{world.name}'", "no World Output node")


def test_world_with_nothing_on_surface_is_named(scene):
    world = ws.constant_world(scene, (1.0, 1.0, 1.0))
    world.node_tree.links.clear()
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, f"world '{world.name}'", "nothing is connected", "Surface")


def test_environment_texture_without_image_is_named(scene):
    world = ws.environment_world(scene, None)
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    ws.assert_one_line_naming(caught.value, f"world '{world.name}'", "'Environment Texture' has no image")

"""The Cycles-render fallback against the direct image path, and muted nodes.

A world the reader cannot read directly (a linked Background Strength, a Mix shader)
is rendered by Cycles to a 256x128 equirect (box filter 1 px, 64 samples) and that is
projected. For the same environment image the two paths must give the same
coefficients; how close depends on the texture's interpolation:

- Closest: each render pixel is a texel exactly (the panorama lays pixels out like
  the image and every sample of a 1-px box lands in its own texel), so the two agree
  to float32 rounding and the rare sample that crosses a texel edge.
- Linear (Blender's default): a pixel is the mean of the bilinear interpolant over
  its footprint, which is the image blurred by [1/8, 3/4, 1/8] along each axis; the
  tolerance is derived from that blur, and the render must be nearer the blurred
  image's projection than the plain one.

Cycles itself is the oracle for muted nodes: the reader must agree with a render of
the same world.
"""

import glob
import os
import tempfile

import bpy
import numpy as np
import pytest

import world_scenes as ws
from shprt_addon.blender.scene.world_reader import WorldError, project_world
from shprt_addon.blender.scene.world_render import render_world_equirect
from shprt_addon.core.env.projection import project_equirect
from shprt_addon.core.env.equirect import equirect_directions

pytestmark = pytest.mark.blender

RENDER_SIZE = (256, 128)
#: Relative to L00: the Closest render equals the image except where one of a
#: pixel's 64 jittered samples crosses into the neighbouring texel (0.7 % of the
#: pixels of a random image); measured 1.7e-5 of L00 on the noisy test image
#: (4e-6 on a smoother one), allowed 6 times that.
CLOSEST_RELATIVE = 1e-4
#: |render - direct| may be up to this many times the effect of the [1/8, 3/4, 1/8]
#: blur on the coefficients. Measured 1.38 times on the test image (0.94 on one with
#: a dimmer cap): the blur, plus the bias of 64 samples of the bilinear texture at
#: the cap's 20:1 edges (a residual of 0.8 blur effects after the blur is modelled)
#: and the pole rows, where Cycles' look-up wraps differently from the model.
BLUR_MARGIN = 2.5
BLUR = (1 / 8, 3 / 4, 1 / 8)


def noisy_environment(width, height, seed=0):
    """(h, w, 3): a smooth colour gradient, a bright oblique cap, 20 % texel noise."""
    d = equirect_directions(width, height)
    pixels = 1.0 + 0.5 * d
    pixels += ws.equirect_cap(width, height, (0.8, -0.48, 0.36), 10.0, 20.0)
    return pixels * (1.0 + 0.2 * np.random.default_rng(seed).random((height, width, 1)))


def blurred(pixels):
    """The [1/8, 3/4, 1/8] blur of a Linear look-up averaged over a pixel (rows edge-clamped)."""
    a, b, c = BLUR
    padded = np.pad(pixels, ((1, 1), (0, 0), (0, 0)), mode="edge")
    rows = a * padded[:-2] + b * padded[1:-1] + c * padded[2:]
    return a * np.roll(rows, 1, axis=1) + b * rows + c * np.roll(rows, -1, axis=1)


def force_render_by_value_node(world):
    """Background Strength driven by a Value node of 1: the reader must render."""
    tree = world.node_tree
    value = tree.nodes.new('ShaderNodeValue')
    value.outputs[0].default_value = 1.0
    tree.links.new(value.outputs[0], tree.nodes['Background'].inputs['Strength'])


def force_render_by_mix_shader(world):
    """The Background mixed with itself (factor 0.5): the same light, but not a Background."""
    tree = world.node_tree
    background, output = tree.nodes['Background'], tree.nodes['World Output']
    mix = tree.nodes.new('ShaderNodeMixShader')
    mix.inputs['Fac'].default_value = 0.5
    tree.links.new(background.outputs['Background'], mix.inputs[1])
    tree.links.new(background.outputs['Background'], mix.inputs[2])
    tree.links.new(mix.outputs['Shader'], output.inputs['Surface'])


def direct_then_rendered(scene, pixels, interpolation, force, bands=3, render_width=RENDER_SIZE[0]):
    world = ws.environment_world(scene, ws.float_image("env", pixels), interpolation=interpolation)
    direct = project_world(scene, bands, render_width)
    assert direct.method == 'image'
    force(world)
    rendered = project_world(scene, bands, render_width)
    assert rendered.method == 'render', rendered.method
    assert any("rendered by Cycles" in note for note in rendered.notes)
    return direct.coefficients, rendered.coefficients


def test_render_fallback_equals_direct_path_linear(scene):
    """Linear interpolation: render and direct differ by the bilinear blur, and no more."""
    pixels = noisy_environment(*RENDER_SIZE)
    direct, rendered = direct_then_rendered(scene, pixels, 'Linear', force_render_by_value_node)
    model = project_equirect(blurred(pixels), 3).coefficients
    blur_effect = np.abs(model - direct).max()
    assert 0 < blur_effect < 1e-3 * direct[0].max()           # the blur is a small effect
    difference = np.abs(rendered - direct).max()
    assert difference < BLUR_MARGIN * blur_effect, (difference, blur_effect)
    # A render shifted by one column (1.4 degrees about Z) would be far outside it:
    shifted = project_equirect(np.roll(pixels, 1, axis=1), 3).coefficients
    assert np.abs(shifted - direct).max() > 10 * BLUR_MARGIN * blur_effect


def test_render_fallback_equals_direct_path_closest(scene):
    """Closest interpolation, forced to render by a Mix shader: equal to rounding."""
    pixels = noisy_environment(*RENDER_SIZE, seed=1)
    direct, rendered = direct_then_rendered(scene, pixels, 'Closest', force_render_by_mix_shader)
    assert np.abs(rendered - direct).max() < CLOSEST_RELATIVE * direct[0].max()
    # One column of shift (1.4 degrees about Z) would be far outside that tolerance:
    shifted = project_equirect(np.roll(pixels, 1, axis=1), 3).coefficients
    assert np.abs(shifted - direct).max() > 100 * CLOSEST_RELATIVE * direct[0].max()


def datablock_counts():
    """Datablocks per kind, not counting the Render Result that any render (re)uses."""
    counts = {name: len(getattr(bpy.data, name)) for name in ("scenes", "objects", "cameras", "worlds")}
    counts["images"] = sum(1 for image in bpy.data.images if image.type != 'RENDER_RESULT')
    return counts


def shprt_temp_files():
    return set(glob.glob(os.path.join(tempfile.gettempdir(), "shprt_world_*")))


def test_render_of_world_hidden_from_camera_still_gives_its_light(scene):
    """A world with Ray Visibility > Camera off still lights: the render must show it, then hide it again.

    The render also leaves no datablock and no temporary file behind.
    """
    pixels = noisy_environment(64, 32)
    world = ws.environment_world(scene, ws.float_image("env", pixels), interpolation='Closest')
    direct = project_world(scene, 3).coefficients
    force_render_by_value_node(world)
    world.cycles_visibility.camera = False
    counts = datablock_counts()
    files = shprt_temp_files()
    rendered = project_world(scene, 3, render_width=64)
    assert np.abs(rendered.coefficients - direct).max() < CLOSEST_RELATIVE * direct[0].max()
    assert world.cycles_visibility.camera is False
    assert datablock_counts() == counts
    assert shprt_temp_files() == files


def mute(node_name):
    def change(world):
        world.node_tree.nodes[node_name].mute = True
    return change


def mute_background_links(world):
    for link in world.node_tree.links:
        if link.to_node.name == 'Background':
            link.is_muted = True


@pytest.mark.parametrize("change, method", [
    (mute('Mapping'), 'image'),                 # passes the unrotated direction through
    (mute('Environment Texture'), 'constant'),  # no internal link: the Background's own colour
    (mute_background_links, 'constant'),        # a muted link is no link
], ids=["muted Mapping", "muted Environment Texture", "muted link"])
def test_muted_nodes_are_read_as_cycles_renders_them(scene, change, method):
    """The reader's light of a world with a muted node equals the projection of Cycles' render of it."""
    pixels = ws.equirect_cap(64, 32, (0.8, -0.48, 0.36), 30.0, 4.0) + 0.2
    world = ws.environment_world(scene, ws.float_image("env", pixels), rotation_deg=(30, 20, 50))
    change(world)
    light = project_world(scene, 3)
    assert light.method == method
    truth = project_equirect(render_world_equirect(world, 64), 3).coefficients
    assert np.abs(light.coefficients - truth).max() < CLOSEST_RELATIVE * max(truth[0].max(), 1.0)


def test_muted_background_is_no_light_named_as_such(scene):
    """Cycles renders a world whose Background is muted black; the reader says why, in one line."""
    world = ws.constant_world(scene, (1.0, 1.0, 1.0))
    world.node_tree.nodes['Background'].mute = True
    assert np.abs(render_world_equirect(world, 16)[..., :3]).max() == 0.0
    with pytest.raises(WorldError) as caught:
        project_world(scene, 3)
    message = str(caught.value)
    assert "\n" not in message and "'Background' is muted" in message and f"'{world.name}'" in message

"""Scene lights against Cycles: the units and shapes of every light type, held by Cycles' own bake.

A small, smooth, unoccluded UV sphere at the origin (world black, no other object) is lit by
one light alone; Cycles bakes DIFFUSE with only the DIRECT pass, E / pi per vertex
(docs/INTERFACE.md). As a function of the vertex normal, E's projection on the first three
bands is exactly A_l L_lm (Funk-Hecke): what shprt's 9 coefficients give, with no truncation
to allow for. So Cycles' E / pi is fitted by least squares with 5 bands (so that bands 3 and 4
do not leak into the first three) and its first 9 coefficients are compared with
A_l L_lm / pi of shprt's projection of the same light, seen from the sphere's centre.

The sphere's radius (5 mm) is 1/300 of the nearest light's distance: the light's direction
and distance vary over it by less than 0.3%, far below the tolerance.
"""

import math

import numpy as np
import pytest

from bake_scenes import uv_sphere
from light_scenes import LIGHT_CASES, add_light
from validation_scenes import cycles_direct_diffuse, direct_diffuse_settings, vertex_normals
from shprt_addon.blender.scene.light_sources import light_source
from shprt_addon.core.lights.sources import project_light_source
from shprt_addon.core.sh.basis import sh_basis
from shprt_addon.core.sh.convolution import clamped_cosine_factors

pytestmark = pytest.mark.blender

#: Cycles samples per vertex: small lights are sampled nearly without noise; the 180-degree
#: sun, the noisiest case, measured 0.1% at 64.
SAMPLES = 64
#: Largest difference of a fitted coefficient from shprt's, as a fraction of the DC term.
#: Measured at most 0.5% over LIGHT_CASES (the fit's leak of bands >= 5 of E, which a
#: 48 x 24 sphere's vertices do not integrate away, Cycles' lune loss on a tessellated
#: sphere, and noise); every units factor in question (pi, 4, 4 pi, the soft falloff's
#: d^2 + r^2, the spread's normalisation) is a 10% error or far more.
FIT_TOLERANCE = 0.015
#: A deliberately wrong light must miss FIT_TOLERANCE by this factor.
DISCRIMINATION = 3.0
#: The default run's cases; every case runs with -m slow.
QUICK = ("sun delta", "point large near", "area disk spread 50", "spot scaled")


def fitted_and_ours(scene, case, change=None):
    """(Cycles' fitted 9 coefficients of E / pi, shprt's A_l L_lm / pi), each (9, 3)."""
    kind, location, rotation, settings = LIGHT_CASES[case]
    ball = uv_sphere(scene, "ball", segments=48, rings=24, radius=0.005)
    light = add_light(scene, kind, location=location, rotation=rotation, **settings)
    direct_diffuse_settings(scene, SAMPLES)
    e_over_pi = cycles_direct_diffuse(scene, ball)
    normals = vertex_normals(ball.data)
    weights = np.sqrt(np.clip(1.0 - normals[:, 2] ** 2, 1e-3, None))     # a UV sphere's rings: area ~ sin
    fit, *_ = np.linalg.lstsq(sh_basis(normals, 5) * weights[:, None], e_over_pi * weights[:, None], rcond=None)
    source = light_source(light)
    if change:
        change(source)
    ours = clamped_cosine_factors(3)[:, None] * project_light_source(source, [0, 0, 0], 3) / math.pi
    return fit[:9], ours


def worst(fit, ours):
    return float(np.max(np.abs(fit - ours)) / abs(ours[0, 0]))


@pytest.mark.parametrize("case", [pytest.param(c, marks=() if c in QUICK else pytest.mark.slow)
                                  for c in LIGHT_CASES])
def test_light_matches_cycles(scene, case):
    fit, ours = fitted_and_ours(scene, case)
    assert worst(fit, ours) < FIT_TOLERANCE, (case, fit[:, 0], ours[:, 0])


def test_the_comparison_can_fail(scene):
    """The sphere falloff instead of the soft one (Blender's default) for a large, near point
    light, or a spread left out, misses the tolerance by far."""
    def sphere(source):
        source.soft_falloff = False
    fit, ours = fitted_and_ours(scene, "point large near", sphere)
    assert worst(fit, ours) > DISCRIMINATION * FIT_TOLERANCE


def test_a_round_cone_for_the_scaled_spot_fails(scene):
    """The spot's cone taken from its rotation alone (the scale left out, as before) misses by far:
    Cycles' cone is elliptical under a non-uniform scale, and so is shprt's."""
    def round_cone(source):
        linear = source.matrix[:3, :3]
        source.matrix[:3, :3] = linear / np.linalg.norm(linear, axis=0)
    fit, ours = fitted_and_ours(scene, "spot scaled", round_cone)
    # (against Cycles' DC: the round cone leaves the ball outside it, so its own DC is 0)
    assert float(np.max(np.abs(fit - ours)) / abs(fit[0, 0])) > DISCRIMINATION * FIT_TOLERANCE


def test_leaving_out_the_spread_fails(scene):
    def no_spread(source):
        source.spread = math.pi
    fit, ours = fitted_and_ours(scene, "area disk spread 50", no_spread)
    assert worst(fit, ours) > DISCRIMINATION * FIT_TOLERANCE


#: Suzanne on a plane under a disk light of 60 degrees' angular radius, 20 m above (so nearly
#: distant): benchmarks/light_size_error.py measured 4.8% RMS of E / pi (of the mean) with 512
#: rays on Suzanne subdivided once against two Cycles seeds with their noise taken out; this
#: test (256 rays, one 64-sample Cycles bake, its ~2% noise left in) measured 6.0%, and the
#: light turned 90 degrees about X 113%.
OCCLUDED_TOLERANCE_PERCENT = 8.0
OCCLUDED_HALF_ANGLE = 60.0


@pytest.mark.slow
def test_large_area_light_with_occlusion_matches_cycles(scene):
    from bake_scenes import bake, collection, grid, transfer_of
    from validation_scenes import suzanne
    from shprt_addon.blender.scene.light_sources import group_bounds_centre
    from shprt_addon.core.sh.rotation import rotate_sh
    monkey = suzanne(scene, 1)
    ground = grid(scene, "ground", segments=32, size=6.0)
    bake([monkey], rays=256, occluders=collection(scene, "ground", [ground]))
    centre = group_bounds_centre([monkey])
    radius = 20.0 * math.tan(math.radians(OCCLUDED_HALF_ANGLE))
    light = add_light(scene, 'AREA', "Panel", location=tuple(centre + [0, 0, 20.0]), shape='DISK',
                      size=2 * radius, energy=math.pi ** 2 * radius ** 2)       # radiance 1
    direct_diffuse_settings(scene, SAMPLES)
    reference = cycles_direct_diffuse(scene, monkey)
    coefficients = project_light_source(light_source(light), centre, 3)
    transfer = transfer_of(monkey.data).astype(np.float64)

    def error(c):
        return 100 * math.sqrt(np.mean((transfer @ c / math.pi - reference) ** 2)) / np.mean(reference)

    assert error(coefficients) < OCCLUDED_TOLERANCE_PERCENT
    turned = rotate_sh(coefficients, np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]))
    assert error(turned) > DISCRIMINATION * OCCLUDED_TOLERANCE_PERCENT


def _emission_nodes(light, colour=(1.0, 0.5, 0.25), strength=2.5):
    light.data.use_nodes = True
    emission = light.data.node_tree.nodes["Emission"]
    emission.inputs["Color"].default_value = (*colour, 1.0)
    emission.inputs["Strength"].default_value = strength
    return emission


def test_a_constant_emission_node_tree_scales_the_light_as_in_cycles(scene):
    """A light whose Emission has constant Color and Strength: Cycles multiplies them into the light;
    so does shprt (read from the node tree), and without them the fit misses by far."""
    from light_scenes import LIGHT_CASES as cases
    kind, location, rotation, settings = cases["point soft"]
    ball = uv_sphere(scene, "ball", segments=48, rings=24, radius=0.005)
    light = add_light(scene, kind, location=location, rotation=rotation, **settings)
    _emission_nodes(light)
    direct_diffuse_settings(scene, SAMPLES)
    e_over_pi = cycles_direct_diffuse(scene, ball)
    normals = vertex_normals(ball.data)
    weights = np.sqrt(np.clip(1.0 - normals[:, 2] ** 2, 1e-3, None))
    fit, *_ = np.linalg.lstsq(sh_basis(normals, 5) * weights[:, None], e_over_pi * weights[:, None], rcond=None)
    source = light_source(light)
    assert source.notes == []
    np.testing.assert_allclose(source.strength, 100.0 * np.array([2.5, 1.25, 0.625]), rtol=1e-6)
    ours = clamped_cosine_factors(3)[:, None] * project_light_source(source, [0, 0, 0], 3) / math.pi
    assert worst(fit[:9], ours) < FIT_TOLERANCE, (fit[:9, 0], ours[:, 0])
    source.strength = source.strength / np.array([2.5, 1.25, 0.625])          # the node tree left out
    plain = clamped_cosine_factors(3)[:, None] * project_light_source(source, [0, 0, 0], 3) / math.pi
    assert worst(fit[:9], plain) > DISCRIMINATION * FIT_TOLERANCE
    print(f"node tree: fitted DC / ours {fit[0, 0] / ours[0, 0]:.4f}, worst {100 * worst(fit[:9], ours):.2f}% of DC; "
          f"without the node tree {100 * worst(fit[:9], plain):.0f}%")


def test_a_textured_or_unlinked_node_tree_is_a_note_naming_the_light(scene):
    """Anything but constant Color and Strength is left out, with a note naming the light."""
    light = add_light(scene, 'POINT', "Textured", location=(0, 0, 3), energy=100.0)
    emission = _emission_nodes(light)
    texture = light.data.node_tree.nodes.new('ShaderNodeTexNoise')
    light.data.node_tree.links.new(texture.outputs["Color"], emission.inputs["Color"])
    source = light_source(light)
    np.testing.assert_allclose(source.strength, [100.0] * 3, rtol=1e-6)
    (note,) = source.notes
    assert "light 'Textured'" in note and "Color is linked" in note
    for link in list(light.data.node_tree.links):
        light.data.node_tree.links.remove(link)
    (note,) = light_source(light).notes
    assert "no Emission reaches its Light Output" in note


def test_a_light_with_light_linking_is_a_note_naming_it(scene, cli, tmp_path):
    """Light linking (Receivers/Blockers) is not followed: a note naming the light through the command
    line, where a lamp linked to light one object only was baked onto every object without a word."""
    from bake_scenes import grid, save_blend
    grid(scene, "floor", segments=2)
    lamp = add_light(scene, 'POINT', "Linked", location=(0, 0, 3), energy=100.0)
    import bpy
    receivers = bpy.data.collections.new("receivers")
    scene.collection.children.link(receivers)          # (an unlinked collection is not saved)
    lamp.light_linking.receiver_collection = receivers
    add_light(scene, 'POINT', "Plain", location=(1, 0, 3), energy=100.0)
    blend, report = tmp_path / "linked.blend", tmp_path / "r.json"
    save_blend(blend)
    run = cli("bake", blend, "--rays", "16", "--report", report)
    assert run.returncode == 0, run.stderr
    notes = [line for line in run.stderr.splitlines() if "light linking" in line]      # (as the node trees')
    assert len(notes) == 1 and notes[0].startswith("shprt: note: light 'Linked' uses light linking"), run.stderr

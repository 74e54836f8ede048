"""shprt's irradiance E / pi = T . L / pi against Cycles' DIFFUSE DIRECT vertex bake.

The world is an image that is exactly a 9-coefficient SH function (validation_scenes.
SH_WORLD, positive everywhere), looked up with Closest interpolation. L is what
project_world makes of that image, so the image's texel discretisation is shared by
both sides; shprt bakes the transfer T of the mesh with the ground as an occluder,
and Cycles bakes E / pi of the same vertices with the ground in the scene. What is
left between them is the two renderers' sampling noise and one known difference:
Cycles' geometric-normal test on a smooth, tessellated mesh (validation_scenes.py,
lune_allowance), which can only make Cycles darker.

Every test also shows it can fail: the same comparison with the light turned 90
degrees about Z, mirrored in Y, without any occlusion, or with the object lifted off
the ground misses the tolerances.
"""

import math

import bpy
import numpy as np
import pytest

import validation_scenes as vs
from bake_scenes import bake, collection, expected_open_transfer, grid, transfer_of, uv_sphere
from world_scenes import environment_world, float_image
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.core.sh.rotation import rotate_sh

pytestmark = pytest.mark.blender

#: Default run: Cycles samples per vertex and shprt rays per vertex.
CYCLES_SAMPLES = 128
SHPRT_RAYS = 1024
#: The slow run, on Suzanne subdivided twice (7,958 vertices).
SLOW_CYCLES_SAMPLES = 512
SLOW_SHPRT_RAYS = 1024

#: Per-vertex standard deviation of Cycles' E / pi times sqrt(samples), as a fraction
#: of the mean E / pi. Measured as RMS(seed 0 - seed 1) / sqrt(2): 0.105 on the
#: sphere at 128 spp, 0.125 on Suzanne (subdivided twice) at 512 spp; 0.16 covers
#: both with 28% to spare (test_cycles_noise_is_within_its_model checks it). The
#: independent-sample bound (MIS with the power heuristic keeps each sample within
#: [0, 1.5 L_max]) would be 0.75 L_max / mean = 2.4 here: Cycles' QMC sampler beats
#: it twentyfold, so that bound could not tell a wrong light from noise.
CYCLES_NOISE = 0.16
#: The same for shprt's default (fibonacci) sampler times sqrt(rays), measured
#: against a bake of another seed at 8192 or 16384 rays: 0.048 (sphere), 0.107
#: (Suzanne); its error falls faster than 1 / sqrt(rays) (docs/NOTES-bake.md), so
#: the constant holds at more rays too.
SHPRT_NOISE = 0.14

#: The RMS over a thousand or more vertex differences, each with standard deviation
#: sigma, is within a few % of sigma; the 25% covers the noise constants themselves.
RMS_SPREAD = 1.25
#: The mean difference of V vertices has a standard error sigma / sqrt(V) (the three
#: channels share their rays, so they count once); allow 4 of them either way, plus
#: Cycles' lune allowance on the side where Cycles is darker.
BIAS_STANDARD_ERRORS = 4.0
#: A wrong light (turned, mirrored) or missing occlusion must miss the RMS or the
#: bias tolerance by this factor, so the agreement cannot be luck.
DISCRIMINATION = 5.0
#: The projected image must give back the coefficients it was made from: a smooth
#: function sampled at texel centres, integrated per texel, is off by O(texel^2)
#: (measured 1.2e-4 at 128 x 64).
PROJECTION_TOLERANCE = 1e-3
#: Lifting the object by this much (the ground then shadows it less) must fail.
LIFT = 0.2

#: Rotation by 90 degrees about Z and the mirror y -> -y, as SH operations on L.
TURN_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
MIRROR_Y_SIGNS = np.array([1, -1, 1, 1, -1, -1, 1, 1, 1], float)[:, None]   # Y_lm odd in y: m < 0


def noise_sigma(samples, rays):
    """Per-vertex standard deviation of shprt - Cycles, as a fraction of the mean E / pi."""
    return math.sqrt(CYCLES_NOISE ** 2 / samples + SHPRT_NOISE ** 2 / rays)


def sh_world_light(scene):
    """The SH world on ``scene`` (Closest interpolation) and project_world's 3-band L of it."""
    pixels = vs.sh_world_pixels()
    assert pixels.min() > 0, "the SH world must be positive everywhere"
    environment_world(scene, float_image("sh_world", pixels), interpolation='Closest')
    light = project_world(scene, 3)
    assert light.method == 'image', light.notes
    assert np.abs(light.coefficients - vs.SH_WORLD).max() < PROJECTION_TOLERANCE
    return light.coefficients, pixels.reshape(-1, 3).max(axis=0)


def shprt_irradiance(obj, occluders, light, rays):
    """E / pi per vertex from shprt's stored transfer (float32 attributes) and the light."""
    result = bake([obj], rays=rays, occluders=occluders)
    assert result.objects[0].domain == 'POINT'
    return transfer_of(obj.data).astype(np.float64) @ light / math.pi


def check_against_cycles(label, obj, occluders, light, max_radiance, samples, rays, record_property):
    """The comparison every test here makes; returns (figures, tolerances, E / pi, Cycles' E / pi)."""
    oracle = vs.cycles_direct_diffuse(bpy.context.scene, obj)
    ours = shprt_irradiance(obj, occluders, light, rays)
    assert oracle.min() < 0.1 * oracle.max(), "the scene must have deep shadows"
    figures = vs.compare(ours, oracle)
    sigma = noise_sigma(samples, rays)
    allowance = float(vs.lune_allowance(obj.data, max_radiance).mean()) / figures["mean"]
    vertices = oracle.shape[0]
    tolerances = {"rms": RMS_SPREAD * sigma + allowance,
                  "bias_low": -BIAS_STANDARD_ERRORS * sigma / math.sqrt(vertices),
                  "bias_high": BIAS_STANDARD_ERRORS * sigma / math.sqrt(vertices) + allowance}
    for key in ("rms", "bias"):
        record_property(f"{label}_{key}_percent", 100 * figures[key])
    print(f"{label}: {vertices} vertices, Cycles {samples} spp vs shprt {rays} rays: "
          f"RMS {100 * figures['rms']:.3f}% of mean E/pi {figures['mean']:.4f} (tolerance "
          f"{100 * tolerances['rms']:.3f}%), bias {100 * figures['bias']:+.4f}% (tolerance "
          f"{100 * tolerances['bias_low']:+.3f}% .. {100 * tolerances['bias_high']:+.3f}%, of which lune "
          f"{100 * allowance:.3f}%), max |d| {100 * figures['max']:.2f}%")
    assert figures["rms"] <= tolerances["rms"]
    assert tolerances["bias_low"] <= figures["bias"] <= tolerances["bias_high"]
    return figures, tolerances, ours, oracle


def assert_wrong_answers_fail(obj, light, oracle, tolerances):
    """A turned or mirrored light and missing occlusion each miss by DISCRIMINATION x a tolerance."""
    transfer = transfer_of(obj.data).astype(np.float64)
    open_transfer = expected_open_transfer(vs.vertex_normals(obj.data))
    wrong = {"light turned 90 deg about Z": transfer @ rotate_sh(light, TURN_Z) / math.pi,
             "light mirrored in Y": transfer @ (light * MIRROR_Y_SIGNS) / math.pi,
             "no occlusion at all": open_transfer @ light / math.pi}
    for label, values in wrong.items():
        figures = vs.compare(values, oracle)
        missed = max(figures["rms"] / tolerances["rms"], figures["bias"] / tolerances["bias_high"],
                     figures["bias"] / tolerances["bias_low"])
        print(f"  {label}: RMS {100 * figures['rms']:.2f}%, bias {100 * figures['bias']:+.2f}% "
              f"({missed:.1f} x its tolerance)")
        assert missed > DISCRIMINATION, f"{label} would pass too: {figures}"


def assert_lifting_fails(obj, occluders, light, oracle, tolerances, rays):
    """shprt's bake of the object lifted by LIFT (less ground shadow) fails the comparison."""
    obj.location.z += LIFT
    bpy.context.view_layer.update()
    figures = vs.compare(shprt_irradiance(obj, occluders, light, rays), oracle)
    obj.location.z -= LIFT
    print(f"  lifted by {LIFT}: RMS {100 * figures['rms']:.2f}%, bias {100 * figures['bias']:+.3f}%")
    assert figures["rms"] > tolerances["rms"] or not (
        tolerances["bias_low"] <= figures["bias"] <= tolerances["bias_high"])


def sphere_on_ground(scene):
    ground = grid(scene, "ground", segments=16, size=4.0)
    ball = uv_sphere(scene, "ball", segments=64, rings=32, radius=0.8, location=(0.1, -0.1, 0.9))
    return ball, collection(scene, "occluders", [ground])


def suzanne_on_ground(scene):
    ground = grid(scene, "ground", segments=64, size=6.0)
    head = vs.suzanne(scene, levels=2)
    return head, collection(scene, "occluders", [ground])


def test_sh_world_irradiance_agrees_with_cycles_on_a_sphere(scene, record_property):
    """A smooth UV sphere (1,986 vertices) 0.1 above a grid, lit by the SH world: shprt's T . L / pi at
    1024 rays and Cycles' DIFFUSE DIRECT at 128 spp differ by an RMS within the two renderers' noise
    (RMS_SPREAD x noise_sigma) and have no bias beyond BIAS_STANDARD_ERRORS standard errors (plus the
    lune allowance on Cycles' dark side); a turned or mirrored light, no occlusion, or the sphere
    lifted by 0.2 each fail."""
    light, max_radiance = sh_world_light(scene)
    ball, occluders = sphere_on_ground(scene)
    vs.direct_diffuse_settings(scene, CYCLES_SAMPLES)
    _, tolerances, _, oracle = check_against_cycles("sphere", ball, occluders, light, max_radiance,
                                                    CYCLES_SAMPLES, SHPRT_RAYS, record_property)
    assert_wrong_answers_fail(ball, light, oracle, tolerances)
    assert_lifting_fails(ball, occluders, light, oracle, tolerances, SHPRT_RAYS)


@pytest.mark.slow
def test_sh_world_irradiance_agrees_with_cycles_on_suzanne(scene, record_property):
    """Suzanne subdivided twice (7,958 vertices, self-occluding) resting on a grid, lit by the SH world:
    shprt at 1024 rays against Cycles at 512 spp, the same tolerances from the same noise model; the
    turned and mirrored lights and no occlusion each fail. (An independent check measured RMS 1.0%
    and bias +0.05% on this scene.)"""
    light, max_radiance = sh_world_light(scene)
    head, occluders = suzanne_on_ground(scene)
    vs.direct_diffuse_settings(scene, SLOW_CYCLES_SAMPLES)
    _, tolerances, _, oracle = check_against_cycles("suzanne", head, occluders, light, max_radiance,
                                                    SLOW_CYCLES_SAMPLES, SLOW_SHPRT_RAYS, record_property)
    assert_wrong_answers_fail(head, light, oracle, tolerances)


@pytest.mark.slow
def test_cycles_noise_is_within_its_model(scene, record_property):
    """CYCLES_NOISE is an assumption of the tolerances above: two Cycles bakes of the sphere scene with
    different seeds differ per vertex by RMS sqrt(2) x Cycles' sigma, which must stay below the model's
    sqrt(2) CYCLES_NOISE / sqrt(samples) (and be non-zero: the seeds really differ)."""
    sh_world_light(scene)
    ball, _ = sphere_on_ground(scene)
    vs.direct_diffuse_settings(scene, CYCLES_SAMPLES, seed=0)
    first = vs.cycles_direct_diffuse(scene, ball, "seed0")
    scene.cycles.seed = 1
    second = vs.cycles_direct_diffuse(scene, ball, "seed1")
    measured = vs.compare(first, second)["rms"] / math.sqrt(2) * math.sqrt(CYCLES_SAMPLES)
    record_property("cycles_noise_constant", measured)
    print(f"Cycles noise: {measured:.4f} x mean / sqrt(spp) (model {CYCLES_NOISE})")
    assert 0 < measured <= CYCLES_NOISE

"""SHPRT_AO (T0 / 0.886227) against Cycles' own AO bake: an independent renderer as the oracle.

Cycles' AO is cosine-weighted with rays of length world.light_settings.distance
(docs/NOTES-blender.md), so with the distance far beyond the scene both estimate the
same quantity: the cosine-weighted visible fraction of the hemisphere. A
POINT-domain Cycles bake averages the vertex's corners, each baked with its own
normal; both meshes here are smooth (a flat grid's corners share +Z anyway, the
sphere is shade-smooth), so a vertex has one normal on both sides.
"""

import math

import bpy
import numpy as np
import pytest

from bake_scenes import attribute_array, bake, grid, uv_sphere
from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles

pytestmark = pytest.mark.blender

#: Cycles samples (one AO ray each per vertex) and shprt rays per vertex.
CYCLES_SAMPLES = 128
SHPRT_RAYS = 1024

#: A [0, 1] visibility average over N rays has a standard deviation of at most
#: 0.5 / sqrt(N) (p(1-p) <= 1/4). The two bakes are independent, so a vertex's
#: difference has sigma <= sqrt(0.25/N + 0.25/M) = 0.047.
SIGMA_BOUND = math.sqrt(0.25 / CYCLES_SAMPLES + 0.25 / SHPRT_RAYS)

#: The RMS over ~400 vertices of differences whose sigmas are each <= SIGMA_BOUND
#: is itself <= SIGMA_BOUND in expectation; its relative spread is about
#: sqrt(2 / 400) = 7 %, so 1.25 x is over 3 of those above the worst case.
RMS_TOLERANCE = 1.25 * SIGMA_BOUND

#: The mean difference of V independent vertices has a standard error
#: <= SIGMA_BOUND / sqrt(V); allow 4 of them (a bias from a ray offset or a wrong
#: weighting is larger: lifting the sphere by 0.1 gives 0.016, above this).
BIAS_STANDARD_ERRORS = 4.0

#: Cycles' AO ray length, far beyond the 4.5-unit scene.
AO_DISTANCE = 1000.0


def _cycles_ao(scene, objects):
    world = bpy.data.worlds.new("AOWorld")
    scene.world = world
    world.light_settings.distance = AO_DISTANCE
    configure_cycles(scene, CYCLES_SAMPLES, seed=0)
    return [values[:, 0].astype(np.float64) for values in bake_vertex_colors(scene, objects, 'AO', "cycles_ao")]


@pytest.mark.parametrize("sampler", ["fibonacci", "stratified", "sobol"])
def test_ao_agrees_with_cycles_ao_bake(scene, sampler, record_property):
    """On a grid under a smooth sphere (403 vertices, AO from 0.05 to 1), shprt's AO and Cycles' AO bake
    differ per vertex by an RMS within RMS_TOLERANCE (from both sample counts) and have no mean bias
    beyond BIAS_STANDARD_ERRORS standard errors."""
    ground = grid(scene, "ground", segments=16, size=3.0)
    ball = uv_sphere(scene, "ball", segments=16, rings=8, radius=0.8, location=(0.1, -0.1, 0.9))
    objects = [ground, ball]
    oracle = np.concatenate(_cycles_ao(scene, objects))
    bake(objects, rays=SHPRT_RAYS, sampler=sampler)
    ours = np.concatenate([attribute_array(o.data, "SHPRT_AO")[:, 0].astype(np.float64) for o in objects])
    assert oracle.min() < 0.2 and np.mean(oracle < 0.8) > 0.3, "the scene must have real occlusion"
    difference = ours - oracle
    rms = float(np.sqrt(np.mean(difference ** 2)))
    bias = float(difference.mean())
    bias_tolerance = BIAS_STANDARD_ERRORS * SIGMA_BOUND / math.sqrt(difference.size)
    record_property("ao_rms", rms)
    record_property("ao_bias", bias)
    print(f"AO vs Cycles ({sampler}, {difference.size} vertices, {CYCLES_SAMPLES} / {SHPRT_RAYS} rays): "
          f"RMS {rms:.5f} (tolerance {RMS_TOLERANCE:.4f}), bias {bias:+.5f} (tolerance {bias_tolerance:.4f}), "
          f"max |d| {np.abs(difference).max():.4f}")
    assert rms <= RMS_TOLERANCE
    assert abs(bias) <= bias_tolerance

"""Vertex normals that depart from their faces (scans, custom normals): the choice held against Cycles.

Cycles' AO bake samples the cosine hemisphere of the shading normal N and darkens a ray that leaves below
the geometric surface (its own triangle blocks it: kernel/light/sample.h, shadow_ray_offset). shprt does
the same with the mean geometric normal of a point's own faces: its ray lift goes along that normal and a
ray below its plane counts as blocked (core/bake/transfer.py: below_own_faces). On an open plane the answer
is then known: the cosine-weighted share of the hemisphere about N that lies above the plane. Before, a
normal tilted more than 90 degrees lifted the origin below the plane and its rays saw the space under it.
"""

import math

import bpy
import numpy as np
import pytest

from bake_scenes import attribute_array, bake

pytestmark = pytest.mark.blender

#: shprt at 1024 rays: the standard error of an AO near 0.5 is 0.5 / 32 = 0.016 (less with the
#: Fibonacci set); 0.05 is three of them and covers the known answer's quadrature error (1e-4).
KNOWN_ANSWER_TOLERANCE = 0.05
#: Cycles at 128 samples: per vertex standard error up to 0.5 / sqrt(128) = 0.044; the mean over a group
#: of n vertices is within 3 * 0.044 / sqrt(n) of shprt's (0.06 for the smallest group, 5 vertices).
#: Before, shprt's mean over the vertices tilted beyond 90 degrees was 0.43 to 0.84 above Cycles'.
CYCLES_SAMPLES = 128
CYCLES_GROUP_TOLERANCE = 0.08


def share_above_plane(tilt):
    """The cosine-weighted share of the hemisphere about a normal ``tilt`` radians from the plane's normal
    that lies above the plane (midpoint quadrature in the normal's frame)."""
    a = (np.arange(600) + 0.5) / 600 * math.pi / 2
    f = (np.arange(600) + 0.5) / 600 * 2 * math.pi
    a, f = np.meshgrid(a, f, indexing="ij")
    weight = np.cos(a) * np.sin(a)
    above = np.sin(a) * np.cos(f) * math.sin(tilt) + np.cos(a) * math.cos(tilt) > 0
    return float((weight * above).sum() / weight.sum())


def noisy_plane(scene):
    """A flat 2 x 2 grid (7 x 7 vertices) with custom vertex normals tilted 0 .. 150 degrees at random."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=2.0)
    obj = bpy.context.object
    obj.data.shade_smooth()
    rng = np.random.default_rng(1)
    count = len(obj.data.vertices)
    tilt, turn = np.radians(rng.uniform(0.0, 150.0, count)), rng.uniform(0.0, 2 * math.pi, count)
    normals = np.stack([np.sin(tilt) * np.cos(turn), np.sin(tilt) * np.sin(turn), np.cos(tilt)], axis=1)
    obj.data.normals_split_custom_set_from_vertices([tuple(n) for n in normals])
    co = np.array([v.co for v in obj.data.vertices])
    return obj, tilt, np.all(np.abs(co[:, :2]) < 0.99, axis=1)


def test_noisy_normals_on_an_open_plane_see_only_what_is_above_it(scene):
    """Every interior vertex's AO is the share of its normal's hemisphere above the plane, within
    KNOWN_ANSWER_TOLERANCE, whatever the tilt (up to 150 degrees)."""
    obj, tilt, interior = noisy_plane(scene)
    bake([obj], rays=1024)
    ao = attribute_array(obj.data, "SHPRT_AO")[:, 0]
    exact = np.array([share_above_plane(t) for t in tilt])
    worst = np.abs(ao - exact)[interior].max()
    print(f"noisy normals: largest |AO - known answer| {worst:.4f} over {interior.sum()} interior vertices")
    assert worst < KNOWN_ANSWER_TOLERANCE


def test_noisy_normals_agree_with_cycles_ao_bake(scene):
    """The same plane baked by Cycles (AO, vertex colours, 128 samples): grouped by tilt, shprt's mean AO is
    within CYCLES_GROUP_TOLERANCE of Cycles' in every group, the tilts beyond 90 degrees included."""
    obj, tilt, interior = noisy_plane(scene)
    bake([obj], rays=1024)
    ours = attribute_array(obj.data, "SHPRT_AO")[:, 0].astype(np.float64)
    world = bpy.data.worlds.new("AOWorld")
    scene.world = world
    world.light_settings.distance = 1000.0
    scene.cycles.samples = CYCLES_SAMPLES
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    attribute = obj.data.color_attributes.new("cycles_ao", 'FLOAT_COLOR', 'POINT')
    obj.data.color_attributes.active_color = attribute
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    scene.render.bake.target = 'VERTEX_COLORS'
    bpy.ops.object.bake(type='AO', target='VERTEX_COLORS')
    cycles = attribute_array(obj.data, "cycles_ao")[:, 0].astype(np.float64)
    degrees = np.degrees(tilt)
    for low, high in [(0, 60), (60, 90), (90, 120), (120, 150)]:
        group = interior & (degrees >= low) & (degrees < high)
        gap = float(np.mean(ours[group] - cycles[group]))
        print(f"tilt {low}..{high} deg ({group.sum()} vertices): mean shprt - Cycles {gap:+.4f}")
        assert group.sum() >= 3 and abs(gap) < CYCLES_GROUP_TOLERANCE, (low, high, gap)

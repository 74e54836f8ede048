"""Texel AO against Cycles' own AO bake into an image of the same UV map, and the normal-map detail figure."""

import math

import bpy
import numpy as np
import pytest

from shprt_addon.core.bake.transfer import AO_NORMALISER
from shprt_addon.core.texels.coverage import covered_mask, rasterise_tiles
from bake_scenes import bake, attribute_array
from texel_scenes import (cycles_ao_image, normal_map_material, texel_bake, texel_transfer, uv_grid, uv_sphere,
                          uv_triangles_of)

pytestmark = [pytest.mark.blender, pytest.mark.slow]

#: Cycles samples (one AO ray each per texel) and shprt rays per texel.
CYCLES_SAMPLES = 128
SHPRT_RAYS = 1024

#: As in test_bake_cycles_ao.py: two independent [0, 1] averages of N and M rays differ by
#: sigma <= sqrt(0.25 / N + 0.25 / M) per texel, and an RMS over thousands of texels is
#: within 1.25 sigma; the mean difference within 4 standard errors.
SIGMA_BOUND = math.sqrt(0.25 / CYCLES_SAMPLES + 0.25 / SHPRT_RAYS)
RMS_TOLERANCE = 1.25 * SIGMA_BOUND
BIAS_STANDARD_ERRORS = 4.0

MAP_SIZE = 64


def compare(ours, oracle):
    difference = ours - oracle
    return float(np.sqrt(np.mean(difference ** 2))), float(difference.mean()), difference.size


def interior_texels(obj):
    """(h, w) bool: texels whose centre is inside one triangle and that no other triangle touches,
    where Cycles (which bakes texel centres inside triangles) and the texel bake sample the same point."""
    single = np.zeros(MAP_SIZE * MAP_SIZE, dtype=bool)
    for tile in rasterise_tiles(uv_triangles_of(obj), MAP_SIZE, MAP_SIZE, samples=1):
        counts = np.bincount(tile.sample_texel, minlength=MAP_SIZE * MAP_SIZE)
        single |= counts == 1
    return single.reshape(MAP_SIZE, MAP_SIZE)


def test_texel_ao_agrees_with_cycles_ao_bake_into_an_image(scene):
    ground = uv_grid(scene, "ground", segments=8, size=3.0)
    uv_sphere(scene, "ball", segments=24, rings=12, radius=0.8, location=(0.1, -0.1, 0.9))
    oracle, baked = cycles_ao_image(scene, ground, MAP_SIZE, MAP_SIZE, CYCLES_SAMPLES)
    texel_bake([ground], width=MAP_SIZE, rays=SHPRT_RAYS, dilate=0)
    t, filled = texel_transfer("ground")
    ours = t[..., 0] / AO_NORMALISER
    where = baked & filled & interior_texels(ground)
    assert where.sum() > 0.9 * MAP_SIZE * MAP_SIZE
    assert oracle[where].min() < 0.3, "the ball must shadow the ground"
    rms, bias, count = compare(ours[where], oracle[where])
    print(f"texel AO vs Cycles' image AO bake ({count} texels, {CYCLES_SAMPLES} / {SHPRT_RAYS} rays): "
          f"RMS {rms:.5f} (tolerance {RMS_TOLERANCE:.4f}), bias {bias:+.5f}")
    assert rms <= RMS_TOLERANCE
    assert abs(bias) <= BIAS_STANDARD_ERRORS * SIGMA_BOUND / math.sqrt(count)


#: Ridges of the normal map: heights h(u) = A sin(2 pi F u) over a plane of side 2, so the
#: tangent-space normal tilts by up to atan(2 pi F A / 2) about the tangent's axis.
RIDGES = 6
RIDGE_TILT_DEGREES = 50.0


def ridge_normal_map(size):
    """(size, size, 3) linear colours of a tangent-space normal map of ridges along v (a height field
    sampled finely, as a bake from a high-poly ridged plane would give)."""
    u = (np.arange(size) + 0.5) / size
    slope = math.tan(math.radians(RIDGE_TILT_DEGREES)) * np.cos(2 * math.pi * RIDGES * u)
    n = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return np.broadcast_to((0.5 + 0.5 * n)[None, :, :], (size, size, 3))


def test_normal_map_detail_texels_follow_cycles_and_vertices_do_not(scene, record_property):
    """A low-poly plane (8 triangles) with a ridged normal map under a ball: the texel AO (perturbed normals)
    against Cycles' AO bake of the same mesh and normal map, beside the vertex bake read at the texels."""
    plane = uv_grid(scene, "plane", segments=2, size=3.0)
    uv_sphere(scene, "ball", segments=24, rings=12, radius=0.8, location=(0.1, -0.1, 0.9))
    image = normal_map_material(plane, (0.5, 0.5, 1.0), size=128)
    image.pixels.foreach_set(np.concatenate([ridge_normal_map(128), np.ones((128, 128, 1))], axis=2)
                             .astype(np.float32).ravel())
    oracle, baked = cycles_ao_image(scene, plane, MAP_SIZE, MAP_SIZE, CYCLES_SAMPLES)
    texel_bake([plane], width=MAP_SIZE, rays=SHPRT_RAYS, dilate=0)
    t, filled = texel_transfer("plane")
    texel_ao = t[..., 0] / AO_NORMALISER
    # The vertex bake, read at each texel centre: the plane's 3 x 3 vertices interpolated over the grid.
    bake([plane], rays=SHPRT_RAYS)
    vertex_ao = attribute_array(plane.data, "SHPRT_AO")[:, 0].astype(np.float64)
    co = np.array([v.co[:2] for v in plane.data.vertices])
    order = np.lexsort((co[:, 0], co[:, 1]))
    lattice = vertex_ao[order].reshape(3, 3)                  # rows along y (v), columns along x (u)
    centres = (np.arange(MAP_SIZE) + 0.5) / MAP_SIZE * 2
    ix = iy = np.clip(centres.astype(int), 0, 1)              # the lattice cell of each texel centre
    fx = fy = centres - ix
    grid_x = lattice[:, ix] * (1 - fx) + lattice[:, ix + 1] * fx                    # (3, W)
    vertex_read = grid_x[iy, :] * (1 - fy)[:, None] + grid_x[iy + 1, :] * fy[:, None]   # (H, W)
    where = baked & filled & interior_texels(plane)
    texel_rms, texel_bias, count = compare(texel_ao[where], oracle[where])
    vertex_rms, vertex_bias, _ = compare(vertex_read[where], oracle[where])
    record_property("normal_map_texel_rms", texel_rms)
    record_property("normal_map_vertex_rms", vertex_rms)
    print(f"normal-map detail ({count} texels): texel AO vs Cycles RMS {texel_rms:.4f} (bias {texel_bias:+.4f}); "
          f"vertex AO vs Cycles RMS {vertex_rms:.4f} (bias {vertex_bias:+.4f})")
    assert abs(texel_bias) <= BIAS_STANDARD_ERRORS * SIGMA_BOUND / math.sqrt(count)
    assert texel_rms <= RMS_TOLERANCE < vertex_rms
    assert vertex_rms > 3 * texel_rms

"""Visibility through the Blender path: open surfaces, closed boxes, shadows between objects.

Known answers: a point nothing occludes gets exactly A_l Y_lm(n) (the estimator is
exact then); a point every ray of which is blocked gets exactly 0; a point under
the centre of a floating cube sees the cube's bottom square, whose cosine-weighted
form factor is closed form.
"""

import math

import bpy
import numpy as np
import pytest

from shprt_addon.blender.scene.attributes import clear_bake
from bake_scenes import (T0_OPEN, attribute_array, bake, collection, cube, expected_open_transfer, grid,
                         transfer_of, vertex_positions_world)

pytestmark = pytest.mark.blender

#: One float32 ulp at 1: stored values are float32 roundings of exact float64 answers.
FLOAT32_ATOL = float(np.finfo(np.float32).eps)

#: Monte Carlo standard deviation bound of a [0, 1] visibility average over N rays
#: (p(1-p) <= 1/4); a per-vertex check allows this many of them.
SIGMA_COUNT = 4.0


def mc_bound(rays):
    return 0.5 / math.sqrt(rays)


def corner_form_factor(a, b, c):
    """Cosine-weighted form factor from a point to a parallel a x b rectangle at height c with one corner
    straight above it (Howell's catalogue, C-11 as a point-to-rectangle factor)."""
    x, y = a / c, b / c
    sx, sy = math.sqrt(1 + x * x), math.sqrt(1 + y * y)
    return (x / sx * math.atan(y / sx) + y / sy * math.atan(x / sy)) / (2 * math.pi)


def under_square_form_factor(px, py, half, height):
    """Form factor from (px, py, 0), facing +Z, to the square [-half, half]^2 at z = height (inside its
    footprint: four corner rectangles)."""
    return sum(corner_form_factor(abs(sx * half - px), abs(sy * half - py), height) for sx in (-1, 1) for sy in (-1, 1))


def _world_normal(obj, local=(0.0, 0.0, 1.0)):
    m = np.array(obj.matrix_world, dtype=np.float64)[:3, :3]
    n = np.linalg.inv(m).T @ np.asarray(local, dtype=np.float64)
    return n / np.linalg.norm(n)


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
@pytest.mark.parametrize("how", ["object_scale", "vertex_coordinates"])
def test_open_plane_is_unoccluded_at_every_scale(scene, scale, how):
    """A tilted, off-centre subdivided plane baked alone sees its whole hemisphere from every vertex: T equals
    A_l Y_lm(n) to float32 rounding, whether the scene is 1e-3, 1 or 1e4 units big (so the ray offset
    is relative: an absolute offset would self-shadow at 1e4 or skip geometry at 1e-3)."""
    if how == "object_scale":
        plane = grid(scene, segments=10, size=2.0)
        plane.scale = (scale,) * 3
    else:
        plane = grid(scene, segments=10, size=2.0 * scale)
    plane.rotation_euler = (0.3, -0.2, 0.5)
    plane.location = (3.0 * scale, -2.0 * scale, 1.0 * scale)
    bpy.context.view_layer.update()
    bake([plane], rays=64)
    assert plane.data["shprt"]["domain"] == 'POINT'
    expected = expected_open_transfer([_world_normal(plane)], 3)[0]
    stored = transfer_of(plane.data)
    np.testing.assert_allclose(stored, np.broadcast_to(expected, stored.shape), rtol=0, atol=FLOAT32_ATOL)


def test_inside_an_inward_facing_cube_nothing_is_visible(scene):
    """A closed cube with its normals flipped inward sees only itself: every ray is blocked, T = 0 exactly
    at all 24 corners (including the rays that graze its edges and corners)."""
    box = cube(scene, size=2.0, inward=True)
    bake([box], rays=256)
    stored = transfer_of(box.data)
    assert stored.shape == (24, 9)
    assert np.all(stored == 0.0), np.abs(stored).max()


def test_plane_inside_a_closed_occluder_cube_is_black_and_the_cube_gets_nothing(scene):
    """A small plane inside a closed cube that sits in the occluder collection gets T = 0; the occluder
    cube casts shadows but gets no attributes and no metadata."""
    plane = grid(scene, segments=4, size=0.5)
    shell = cube(scene, size=2.0)
    scene.collection.objects.unlink(shell)
    occluders = collection(scene, "Occluders", [shell])
    bake([plane], rays=128, occluders=occluders)
    assert np.all(transfer_of(plane.data) == 0.0)
    assert not [a.name for a in shell.data.attributes if a.name.startswith("SHPRT_")]
    assert "shprt" not in shell.data


# Cube of side 2 HALF floating at height HEIGHT over a 2 x 2 grid of 16 segments.
HALF, HEIGHT = 0.25, 0.15


def _shadow_scene(scene):
    ground = grid(scene, "ground", segments=16, size=2.0)
    box = cube(scene, "box", size=2 * HALF, location=(0, 0, HEIGHT + HALF))
    return ground, box


def _under_the_box(ground):
    p = vertex_positions_world(ground)
    inside = (np.abs(p[:, 0]) < HALF - 1e-6) & (np.abs(p[:, 1]) < HALF - 1e-6)
    assert inside.sum() == 9
    return p, inside


SHADOW_RAYS = 4096

#: From a far corner of the grid the cube is 1.4 away, about 16 degrees above the
#: horizon: it covers < 0.25 sr, weighted by cos(zenith) < 0.3, so it blocks < 0.025
#: of the cosine-weighted hemisphere; with the Monte Carlo allowance AO > 0.95.
FAR_CORNER_AO_MIN = 0.95


def test_cube_casts_its_known_shadow_when_baked_together(scene):
    """Baked as one group, the cube darkens the grid: under its footprint the grid's AO is
    1 - F (F the form factor of the cube's bottom square, 0.77 at the centre), within SIGMA_COUNT
    Monte Carlo bounds; away from the cube the grid is hardly affected (AO of the far corners is above
    FAR_CORNER_AO_MIN)."""
    ground, box = _shadow_scene(scene)
    bake([ground, box], rays=SHADOW_RAYS)
    p, inside = _under_the_box(ground)
    ao = attribute_array(ground.data, "SHPRT_AO")[:, 0].astype(np.float64)
    expected = np.array([1 - under_square_form_factor(x, y, HALF, HEIGHT) for x, y in p[inside, :2]])
    assert expected.max() < 0.5, "the shadow must be deep enough to mean something"
    np.testing.assert_allclose(ao[inside], expected, rtol=0, atol=SIGMA_COUNT * mc_bound(SHADOW_RAYS))
    far = np.all(np.abs(p[:, :2]) == 1.0, axis=1)
    assert far.sum() == 4
    assert np.all(ao[far] > FAR_CORNER_AO_MIN)


def test_baked_apart_there_is_no_shadow(scene):
    """Each object baked alone with the group's occluders only ignores the other: the grid is then unoccluded
    everywhere (T = A_l Y_lm(+Z) exactly) and so is the convex cube."""
    ground, box = _shadow_scene(scene)
    bake([ground], rays=256, occluder_scope="group")
    bake([box], rays=256, occluder_scope="group")
    stored = transfer_of(ground.data)
    np.testing.assert_allclose(stored, np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], stored.shape),
                               rtol=0, atol=FLOAT32_ATOL)
    assert np.abs(attribute_array(ground.data, "SHPRT_T0")[:, 0] - T0_OPEN).max() <= FLOAT32_ATOL
    face = np.array([box.data.polygons[i].normal[:] for i in range(6)])
    corner_face = np.repeat(np.arange(6), 4)
    np.testing.assert_allclose(transfer_of(box.data), expected_open_transfer(face[corner_face]), rtol=0,
                               atol=FLOAT32_ATOL)


def test_occluder_collection_casts_the_same_shadow_and_gets_nothing(scene):
    """With the cube only in the occluder collection and the grid baked alone, the grid's transfer is
    bit-identical to the group bake's (same triangles in the same order, same point indices), and the
    cube gets no attributes."""
    ground, box = _shadow_scene(scene)
    bake([ground, box], rays=256)
    together = transfer_of(ground.data).copy()
    clear_bake(box.data)
    occluders = collection(scene, "Occluders", [box])
    scene.collection.objects.unlink(box)
    bake([ground], rays=256, occluders=occluders)
    alone = transfer_of(ground.data)
    p, inside = _under_the_box(ground)
    assert alone[inside, 0].max() < 0.5 * T0_OPEN, "the shadow is there"
    assert np.array_equal(alone, together)
    assert not [a.name for a in box.data.attributes if a.name.startswith("SHPRT_")]
    assert "shprt" not in box.data


@pytest.mark.parametrize("hide", ["hide_set", "hide_viewport", "exclude_collection"])
def test_hidden_occluder_is_reported_not_silently_dropped(scene, hide):
    """The depsgraph does not evaluate hidden objects, so a hidden occluder casts no shadow; the bake must say
    so in a note naming it (the grid is then unoccluded, exactly)."""
    ground, box = _shadow_scene(scene)
    scene.collection.objects.unlink(box)
    occluders = collection(scene, "Occluders", [box])
    if hide == "hide_set":
        box.hide_set(True)
    elif hide == "hide_viewport":
        box.hide_viewport = True
    else:
        bpy.context.view_layer.layer_collection.children["Occluders"].exclude = True
    bpy.context.view_layer.update()
    result = bake([ground], rays=64, occluders=occluders)
    assert any("hidden" in note and "'box'" in note for note in result.notes), result.notes
    assert np.abs(transfer_of(ground.data)[:, 0] - T0_OPEN).max() <= FLOAT32_ATOL


def test_hidden_source_of_a_visible_instance_is_not_reported(scene):
    """A hidden collection whose objects are instanced by a visible empty in the occluders does cast shadows
    (through the instance), so no 'hidden' note names it."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    source = collection(scene, "Source", [cube(scene, "source_cube", size=0.6)])
    scene.collection.objects.unlink(bpy.data.objects["source_cube"])
    instancer = bpy.data.objects.new("instancer", None)
    instancer.instance_type = 'COLLECTION'
    instancer.instance_collection = source
    instancer.location = (0, 0, 0.45)
    occluders = collection(scene, "Occluders", [instancer])
    scene.collection.children.unlink(source)
    occluders.children.link(source)
    bpy.context.view_layer.layer_collection.children["Occluders"].children["Source"].exclude = True
    bpy.context.view_layer.update()
    result = bake([ground], rays=64, occluders=occluders)
    assert transfer_of(ground.data)[:, 0].min() < 0.5 * T0_OPEN
    assert not any("hidden" in note for note in result.notes), result.notes

"""Separate meshes that meet at their edges: no light through the seams (issue 12, item 2).

A vertex on a mesh's border lies in the plane of a separate mesh that meets it there; after float32
rounding its ray origin sat on the outside of that mesh half the time, and half its hemisphere (three
quarters at a room's corner) escaped through the seam. Cycles bakes a vertex nudged towards the centre of
its own triangle (init_from_bake.h: bake_offset_towards_center); shprt moves each origin towards the centre
of its own faces by as much as it lifts it (core/bake/geometry.py: towards_own_faces).
"""

import math

import bpy
import numpy as np
import pytest

from bake_scenes import attribute_array, bake, vertex_positions_world

pytestmark = pytest.mark.blender

#: A wall vertex of a closed room sees nothing; 256 rays resolve an AO of 1/256 = 0.004, so a
#: single escaping ray is below this and a seam (half a hemisphere) is 100 times above it.
CLOSED_AO = 0.01
#: A vertex where a floor meets a 2 m wall sees at most the half space in front of the wall
#: (cosine-weighted AO 0.5 for an infinite wall); the finite wall's ends let a little more in at the
#: floor's corners (measured up to 0.625); a seam leak lets the whole hemisphere in (AO near 1).
QUARTER_SPACE_AO = 0.65
#: ... and at least this: the half space in front of the wall is open (before, the junction vertices of a
#: floor and a wall turned into place came out black: AO 0.000).
HALF_OPEN_AO = 0.45

#: The room's walls: (location, rotation) of a +Z grid turned to face the inside.
ROOM_WALLS = {
    "floor": ((0, 0, -2), (0, 0, 0)), "ceiling": ((0, 0, 2), (math.pi, 0, 0)),
    "west": ((-2, 0, 0), (0, math.pi / 2, 0)), "east": ((2, 0, 0), (0, -math.pi / 2, 0)),
    "south": ((0, -2, 0), (-math.pi / 2, 0, 0)), "north": ((0, 2, 0), (math.pi / 2, 0, 0)),
}


def turned_grid(name, location, rotation, size=4.0, subdivisions=10):
    """A grid placed by an object rotation, as a user builds a wall kit (the rotation rounds its vertices)."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=size,
                                    location=location, rotation=rotation)
    obj = bpy.context.object
    obj.name = name
    return obj


def test_a_room_of_six_separate_walls_is_dark_everywhere(scene):
    """Six separate 10 x 10 grids touching at their edges close a 4 m room with a sphere inside: every wall
    vertex has AO below CLOSED_AO, as in Cycles' bake and a welded room (before: up to 0.754 at the
    borders, 9.5% of the wall vertices above 0.01)."""
    walls = [turned_grid(name, loc, rot) for name, (loc, rot) in ROOM_WALLS.items()]
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.8)
    result = bake(walls + [bpy.context.object], rays=256)
    # The one note: everything inside a closed room is dark everywhere (what an inward-wound mesh also is).
    assert len(result.notes) == 1 and result.notes[0].startswith("7 object(s) dark everywhere"), result.notes
    for wall in walls:
        ao = attribute_array(wall.data, "SHPRT_AO")[:, 0]
        assert ao.max() < CLOSED_AO, f"wall '{wall.name}': AO up to {ao.max():.3f}"


def test_a_floor_meeting_a_wall_sees_only_the_space_in_front_of_it(scene):
    """A 4 m floor and a separate 4 m wall standing on its west edge (turned into place, facing +X): the floor's
    vertices on that edge see the quarter space in front of the wall, AO at most QUARTER_SPACE_AO, never the
    light from behind the wall."""
    floor = turned_grid("floor", (0, 0, -2), (0, 0, 0))
    wall = turned_grid("wall", (-2, 0, 0), (0, math.pi / 2, 0))
    bake([floor, wall], rays=256)
    on_edge = np.abs(vertex_positions_world(floor)[:, 0] + 2.0) < 1e-5
    ao = attribute_array(floor.data, "SHPRT_AO")[:, 0]
    assert on_edge.sum() == 11
    print(f"floor vertices at the wall: AO {ao[on_edge].min():.3f} .. {ao[on_edge].max():.3f}")
    assert np.all(ao[on_edge] <= QUARTER_SPACE_AO) and np.all(ao[on_edge] > HALF_OPEN_AO)
    wall_ao = attribute_array(wall.data, "SHPRT_AO")[:, 0]
    on_floor = np.abs(vertex_positions_world(wall)[:, 2] + 2.0) < 1e-5
    assert np.all(wall_ao[on_floor] <= QUARTER_SPACE_AO)


def test_a_box_standing_on_a_plane(scene):
    """A separate flat-shaded box, turned 30 degrees, standing on a grid: the grid under the box is dark, and the
    box's side vertices on the ground see the quarter space in front of them (its faces meet the ground at
    right angles): AO between HALF_OPEN_AO and QUARTER_SPACE_AO (before: 0.000). The box's bottom faces
    down into the open space under the grid (a grid is one surface, nothing is below it), so its AO is 1,
    not asserted dark."""
    ground = turned_grid("ground", (0.0, 0.0, 0.1), (0.0, 0.0, 0.0), size=4.0, subdivisions=40)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.13, -0.07, 0.6), rotation=(0.0, 0.0, math.radians(30)))
    box = bpy.context.object
    bake([ground, box], rays=256)
    ground_ao = attribute_array(ground.data, "SHPRT_AO")[:, 0]
    g = vertex_positions_world(ground) - [0.13, -0.07, 0.0]
    turn = math.radians(-30)
    local = g[:, :2] @ np.array([[math.cos(turn), math.sin(turn)], [-math.sin(turn), math.cos(turn)]])
    under = np.all(np.abs(local) < 0.45, axis=1)
    assert under.sum() > 50 and ground_ao[under].max() < CLOSED_AO
    box_ao = attribute_array(box.data, "SHPRT_AO")[:, 0]
    corner_vertices = np.empty(len(box.data.loops), np.int32)
    box.data.loops.foreach_get("vertex_index", corner_vertices)
    normals = np.empty(len(box.data.loops) * 3, np.float32)
    box.data.corner_normals.foreach_get("vector", normals)
    normals = normals.reshape(-1, 3)
    low = vertex_positions_world(box)[corner_vertices][:, 2] < 0.11
    bottom, side = low & (normals[:, 2] < -0.99), low & (np.abs(normals[:, 2]) < 0.01)
    assert bottom.sum() == 4 and side.sum() == 8
    print(f"box: bottom AO max {box_ao[bottom].max():.3f}, side vertices on the ground AO "
          f"{box_ao[side].min():.3f} .. {box_ao[side].max():.3f}")
    assert np.all((box_ao[side] <= QUARTER_SPACE_AO) & (box_ao[side] > HALF_OPEN_AO))

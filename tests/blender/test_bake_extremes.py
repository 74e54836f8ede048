"""The Blender path at its extremes: one triangle, duplicated and nearly coincident planes, vertices
with no normal, a 1e5 sun in a dark sky, and float32 storage of the float64 bake.

(Named test_bake_extremes.py, not test_extremes.py: tests/core/test_extremes.py has that
basename, and two test modules of one name cannot be collected together here.)
Not repeated here: zero-area faces (test_bake_bad_input.py), scales 1e-3 .. 1e4
(test_bake_visibility.py).
"""

import math

import bpy
import numpy as np
import pytest

import world_scenes as ws
from bake_scenes import (AO_DIVISOR, attribute_array, bake, collection, cube, expected_open_transfer, grid,
                         mesh_object, read_json, run_cli, save_blend, transfer_of, uv_sphere)
from shprt_addon.blender.bake.bake_job import BakeJob
from shprt_addon.blender.scene.light_projection import project_scene_light
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.core.env.projection import project_equirect
from shprt_addon.core.env.equirect import equirect_directions
from shprt_addon.core.bake.trace_points import scatter_to_elements
from shprt_addon.core.sh.convolution import irradiance
from shprt_addon.core.bake.transfer import RAY_OFFSET_FRACTION, TransferSettings, bake_transfer

pytestmark = pytest.mark.blender

#: One float32 ulp at 1: stored values are float32 roundings of exact float64 answers.
FLOAT32_ATOL = float(np.finfo(np.float32).eps)
#: Round to nearest float32 is within half an ulp: relative error <= 2^-24 (6e-8).
FLOAT32_RELATIVE = 2.0 ** -24


def assert_open(obj, normal=(0.0, 0.0, 1.0)):
    """Every element of ``obj`` holds the unoccluded transfer A_l Y_lm(n) to float32 rounding."""
    stored = transfer_of(obj.data)
    np.testing.assert_allclose(stored, np.broadcast_to(expected_open_transfer([normal])[0], stored.shape),
                               rtol=0, atol=FLOAT32_ATOL)


# --------------------------------------------------------------------------- one triangle

@pytest.mark.parametrize("rays", [1, 64])
def test_a_one_triangle_mesh_bakes_unoccluded(scene, rays):
    """A mesh of one tilted triangle, far from the origin, baked through bake_objects (its own 3 vertices
    and 1 triangle are the whole occluder scene): POINT domain, every vertex exactly the open transfer of
    its (corner) normal at 1 and 64 rays (it does not shadow itself), and no notes."""
    a, b, c = np.array([1e3, 2e3, -5e2]), np.array([1e3 + 0.8, 2e3, -5e2 + 0.1]), np.array([1e3, 2e3 + 0.6, -5e2 + 0.3])
    obj = mesh_object(scene, "triangle", [a, b, c], [(0, 1, 2)])
    result = bake([obj], rays=rays)
    # The corner normal is what shprt (and Blender's shading) uses. Here, 1e3 from the origin, Blender's
    # corner normal is 5e-5 rad off the exact one: float32 arithmetic on coordinates near 1e3.
    corner = np.empty(9, np.float32)
    obj.data.corner_normals.foreach_get("vector", corner)
    normal = corner[:3].astype(np.float64)
    exact = np.cross(b - a, c - a)
    assert np.dot(normal / np.linalg.norm(normal), exact / np.linalg.norm(exact)) > math.cos(1e-4)
    assert result.objects[0].domain == 'POINT' and result.objects[0].vertices == 3
    assert result.notes == [] and result.rays == 3 * rays
    assert_open(obj, normal / np.linalg.norm(normal))


# --------------------------------------------------------------------------- duplicated planes

#: Heights of the second plane over the first, as fractions of the scene's diagonal:
#: coincident, far below the ray lift, just around it, above it. The lift is
#: RAY_OFFSET_FRACTION of each vertex's spacing (its mean one-ring edge: 0.25 to 0.30 on
#: these grids of 0.25 squares and their diagonals), 2.5e-5 to 3.0e-5 here: 0.9e-5 to
#: 1.07e-5 of the diagonal (the old rule, 1e-5 of the diagonal, lifted every vertex by
#: the 1e-5 at which AROUND_OFFSET sits).
BELOW_OFFSET = [0.0, 1e-9, 1e-7, 1e-6, 5e-6]
AROUND_OFFSET = [RAY_OFFSET_FRACTION * 0.28 / math.sqrt(8.0)]
ABOVE_OFFSET = [2e-5, 1e-4, 1e-3]
#: From this height A's border vertices see out sideways through the gap under B. Each ray origin
#: moves towards the centre of its own faces by its lift (the seam fix, test_bake_seams.py), so a
#: border vertex looks out through a gap only two lifts tall (2e-5) from one lift inside it: measured
#: AO 0.14 .. 0.44 there (0.3 and up with the old, unmoved origins); 1e-4 is ten lifts.
SIDE_GAP_RESOLVED = 1e-4


@pytest.mark.parametrize("fraction", BELOW_OFFSET + AROUND_OFFSET + ABOVE_OFFSET)
def test_duplicate_planes_do_not_darken_the_top_surface(scene, fraction):
    """Two identical 2 x 2 grids A and B baked together, B lifted by ``fraction`` of the diagonal.

    B, the top surface, is never darkened by its duplicate: exactly open at every height. Below the ray
    lift (coincident up to 5e-6) A's rays start above B, so A is not darkened either (a coincident
    duplicate shows through, as Blender shows it). From 2e-5 up A is correctly covered: its interior
    vertices get exactly 0, its border vertices still see out sideways (from SIDE_GAP_RESOLVED). In between, at the lift itself
    (about 1e-5 of the diagonal: each vertex's own lift follows its spacing, so some of A's rays start on B
    within float32 rounding, some just above, some just below), nothing is asserted about A (measured and
    printed: A's AO mean 0.994, min 0.742; with the old uniform lift all of A went black there, its open
    border too).
    """
    diagonal = math.sqrt(8.0)
    lower = grid(scene, "A", segments=8, size=2.0)
    upper = grid(scene, "B", segments=8, size=2.0, location=(0.0, 0.0, fraction * diagonal))
    bake([lower, upper], rays=128)
    assert_open(upper)
    ao = attribute_array(lower.data, "SHPRT_AO")[:, 0]
    assert np.all((ao >= 0) & (ao <= 1 + FLOAT32_ATOL))
    print(f"B at {fraction:.0e} of the diagonal above A: A's AO mean {ao.mean():.4f}, min {ao.min():.4f}")
    if fraction in BELOW_OFFSET:
        assert_open(lower)
    elif fraction in ABOVE_OFFSET:
        co = np.empty(len(lower.data.vertices) * 3, np.float32)
        lower.data.vertices.foreach_get("co", co)
        border = np.any(np.abs(co.reshape(-1, 3)[:, :2]) > 0.999, axis=1)
        assert np.all(ao[~border] == 0.0)
        if fraction >= SIDE_GAP_RESOLVED:
            assert np.all(ao[border] > 0.3), "a border vertex sees half its hemisphere through the open side"


# --------------------------------------------------------------------------- no normal

def test_loose_vertex_and_wire_edge_get_zero_transfer_and_a_note(scene):
    """A 2 x 2 quad grid (9 vertices) plus a loose vertex and a 2-vertex wire edge: those 3 vertices have no
    face and so no normal. They get exactly zero transfer (and AO), the report counts them, a note names the
    object and the count, and the 9 grid vertices are exactly open."""
    vertices = [(x, y, 0.0) for y in (0, 1, 2) for x in (0, 1, 2)] + [(5, 5, 5), (6, 6, 6), (7, 6, 6)]
    faces = [(0, 1, 4, 3), (1, 2, 5, 4), (3, 4, 7, 6), (4, 5, 8, 7)]
    obj = mesh_object(scene, "loose", vertices, faces, edges=[(10, 11)])
    result = bake([obj], rays=64)
    assert result.objects[0].domain == 'POINT' and result.objects[0].degenerate == 3
    assert any("'loose'" in note and "3 element(s)" in note for note in result.notes), result.notes
    stored = transfer_of(obj.data)
    assert np.all(stored[9:] == 0.0) and np.all(attribute_array(obj.data, "SHPRT_AO")[9:, :3] == 0.0)
    np.testing.assert_allclose(stored[:9], np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], (9, 9)),
                               rtol=0, atol=FLOAT32_ATOL)


def test_a_loose_vertex_of_a_corner_domain_mesh_has_no_element(scene):
    """A flat-shaded cube (CORNER domain: its corners split 3 ways) with a loose vertex added: a loose vertex
    has no corner, so nothing is stored for it and nothing counts as degenerate (no note); the cube's 24
    corners are all baked. (In the POINT domain the same vertex is an element: zero and counted, above.)"""
    obj = cube(scene, "cube")
    obj.data.vertices.add(1)
    obj.data.vertices[-1].co = (3.0, 3.0, 3.0)
    obj.data.update()
    result = bake([obj], rays=64)
    assert result.objects[0].domain == 'CORNER' and result.objects[0].degenerate == 0
    assert not any("no usable normal" in note for note in result.notes), result.notes
    assert len(obj.data.attributes["SHPRT_T0"].data) == 24
    assert np.all(attribute_array(obj.data, "SHPRT_AO")[:, 0] > 0.99)


@pytest.mark.parametrize("flags", [["--bounces", "1"], ["--bounces", "1", "--method", "M1"],
                                   ["--bounces", "1", "--denoise"]], ids=["bounces", "bounces M1", "bounces denoise"])
def test_an_object_flattened_to_nothing_bakes_to_zero_beside_others_with_bounces(scene, tmp_path, flags):
    """A cube scaled to 0 along z has no usable normal anywhere: it gets zero transfer and a note, also
    when the bake gathers bounces (whose per-point arrays for it then have no rows: a reshape of them
    crashed), and the ground beside it is baked."""
    ground = grid(scene, "Ground", segments=2, size=4.0)
    box = cube(scene, "Box")
    box.scale = (1.0, 1.0, 0.0)
    bpy.context.view_layer.update()
    blend = save_blend(tmp_path / "flat.blend")
    result = run_cli("bake", blend, "--rays", "8", *flags, "--save", tmp_path / "out.blend",
                     "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    report = read_json(tmp_path / "r.json")
    assert any("'Box'" in note and "no usable normal" in note for note in report["notes"]), report["notes"]
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "out.blend"))
    flat, floor = bpy.data.objects["Box"].data, bpy.data.objects["Ground"].data
    assert np.all(transfer_of(flat) == 0.0) and np.all(attribute_array(flat, "SHPRT_TR0")[:, :3] == 0.0)
    assert attribute_array(floor, "SHPRT_AO")[:, 0].max() > 0.5
    del ground


def test_a_closed_mesh_wound_inwards_gets_a_note_that_its_normals_may_point_inwards(scene, tmp_path):
    """A sphere whose faces are wound inwards (its normals point in: every ray starts inside it) bakes
    near 0 everywhere; a note names it and says what to do. The same sphere wound outwards gets no note."""
    import bmesh
    inward = uv_sphere(scene, "inward", location=(0, 0, 0))
    outward = uv_sphere(scene, "outward", location=(3, 0, 0))
    mesh = bmesh.new()
    mesh.from_mesh(inward.data)
    bmesh.ops.reverse_faces(mesh, faces=mesh.faces[:])
    mesh.to_mesh(inward.data)
    mesh.free()
    inward.data.update()
    blend = save_blend(tmp_path / "spheres.blend")
    result = run_cli("bake", blend, "--rays", 16, "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    notes = read_json(tmp_path / "r.json")["notes"]
    dark = [n for n in notes if "dark everywhere" in n]
    assert len(dark) == 1 and "'inward'" in dark[0] and "'outward'" not in dark[0], notes
    assert dark[0].startswith("1 object(s)") and "Recalculate Outside" in dark[0]
    del outward


# --------------------------------------------------------------------------- a sun in a dark sky

#: The world: a 128 x 64 sky of radiance 0.05 with a 2 x 2-texel sun of 1e5 (exact in float32).
SKY, SUN = 0.05, 1e5
SUN_ROWS, SUN_COLUMNS = slice(50, 52), slice(30, 32)


def sun_world_pixels():
    pixels = np.full((64, 128, 3), SKY)
    pixels[SUN_ROWS, SUN_COLUMNS] = SUN
    return pixels


def test_a_sun_in_a_dark_sky_rings_through_project_world_and_hanning_reduces_it(scene):
    """A 1e5 sun in 4 texels of a 0.05 sky, as a world image (Closest): project_world reads it exactly (the
    same coefficients as project_equirect of the float32 texels), and the light's report says its 3-band
    irradiance goes negative (below -3% of the peak) where no real irradiance can; a Hanning window makes
    that dip shallower relative to the peak (measured: -3.7% to -2.7%). Cycles bakes the sky's positive
    E / pi = 0.05 on a quad facing the reported minimum, where the SH gives -7.2: the negative is
    truncation, not light."""
    pixels = sun_world_pixels()
    ws.environment_world(scene, ws.float_image("sun_sky", pixels))
    light = project_world(scene, 3)
    # The image holds float32 texels (1e5 exactly, 0.05 rounded): project_world sees exactly those.
    np.testing.assert_allclose(light.coefficients, project_equirect(pixels.astype(np.float32), 3).coefficients,
                               rtol=1e-12)
    _, windowed, report = project_scene_light(scene, bands=3, source='WORLD', window='HANNING')
    raw, hanning = report["irradiance_range"], report["windowed_irradiance_range"]
    assert raw["negative"] and raw["min_luminance"] / raw["max_luminance"] < -0.03
    assert hanning["min_luminance"] / hanning["max_luminance"] > raw["min_luminance"] / raw["max_luminance"]
    print(f"sun world: 3-band irradiance luminance {raw['min_luminance']:.1f} .. {raw['max_luminance']:.1f} "
          f"(ratio {raw['min_luminance'] / raw['max_luminance']:+.4f}); Hanning {hanning['min_luminance']:.1f} "
          f".. {hanning['max_luminance']:.1f} (ratio {hanning['min_luminance'] / hanning['max_luminance']:+.4f})")
    # A quad facing the direction of the minimum: the sun (about 120 degrees away) is behind it.
    n = np.asarray(raw["min_direction"], float)
    sun = equirect_directions(128, 64)[SUN_ROWS, SUN_COLUMNS].reshape(-1, 3)
    assert np.all(sun @ n < -0.3)
    a = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    quad = mesh_object(scene, "facing_the_minimum", [p * a + q * b for p, q in ((-1, -1), (1, -1), (1, 1), (-1, 1))],
                       [(0, 1, 2, 3)])
    assert np.dot(quad.data.polygons[0].normal, n) > 0.999
    sh = irradiance(light.coefficients, n[None])[0] / math.pi
    ws.cycles_scene(scene, samples=16)
    baked = ws.bake_direct_diffuse(scene, quad)[0]
    print(f"  facing the minimum: SH E/pi {sh[0]:+.3f}, Cycles {baked[0]:.5f} (the sky alone: {SKY})")
    assert np.all(sh < 0) and np.all(np.abs(baked - SKY) < 1e-3 * SKY), (sh, baked)


# --------------------------------------------------------------------------- float32 storage

def test_stored_float32_transfer_is_the_float64_bake_rounded(scene):
    """The attributes are float32; the bake computes float64. A sphere over a grid (occluded, so the values
    are not special), baked by bake_objects and again by bake_transfer on the same points and occluder:
    every stored coefficient is the float64 result rounded to nearest float32 (so within 2^-24 = 6e-8
    relative, under the 1e-7 asked), and AO is T_0 / 0.886227 rounded the same way."""
    ground = grid(scene, "ground", segments=8, size=3.0)
    ball = uv_sphere(scene, "ball", segments=16, rings=8, radius=0.6, location=(0.0, 0.0, 0.7))
    settings = TransferSettings(bands=3, rays=256)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    job = BakeJob([ground, ball], depsgraph, settings)
    try:
        expected, first = [], 0
        for target in job.targets:
            samples = target.samples
            per_point = bake_transfer(samples.positions, samples.normals, job.occluder, settings, first_index=first,
                                      spacing=samples.spacing, inward=samples.inward,
                                      face_normals=samples.face_normals)
            expected.append(scatter_to_elements(per_point, samples.element_to_point))
            first += samples.positions.shape[0]
    finally:
        job.discard()
    bake([ground, ball], rays=256)
    for obj, float64 in zip((ground, ball), expected):
        stored = transfer_of(obj.data)
        assert stored.dtype == np.float32
        assert np.array_equal(stored, float64.astype(np.float32))
        big = np.abs(float64) > 1e-30
        relative = np.abs(stored[big].astype(np.float64) - float64[big]) / np.abs(float64[big])
        assert relative.max() <= FLOAT32_RELATIVE < 1e-7
        ao = attribute_array(obj.data, "SHPRT_AO")[:, 0]
        np.testing.assert_allclose(ao, float64[:, 0] / AO_DIVISOR, rtol=1e-6)
        assert np.array_equal(ao, (float64[:, 0] / (math.sqrt(math.pi) / 2)).astype(np.float32))
    assert 0.0 < expected[0][:, 0].min() < 0.5 * expected[0][:, 0].max(), "the sphere must shadow the grid"


# --------------------------------------------------------------------------- local scale

#: A vertex's AO may move by this much when a 10 km plane joins the bake: the float32 frame
#: then spans 10 km (the small scene is rounded to 0.5 mm steps, its lift has a floor of
#: FLOAT32_OFFSET_ULPS of that), which moves a few grazing rays, no more.
HUGE_NEIGHBOUR_AO_CHANGE = 0.05


def test_a_small_scene_beside_a_huge_plane_keeps_its_shadows(scene):
    """A 1 cm grid with a 2 mm cube standing on it, baked alone and then together with a 10 km plane 1 cm below:
    no triangle counts as zero-area (each is judged by its own edges; the old cut, 1e-14 of the squared
    diagonal, dropped every triangle of the small scene as soon as the plane joined), the cube still shadows
    the grid, and no grid vertex's AO moves by HUGE_NEIGHBOUR_AO_CHANGE."""
    ground = grid(scene, "ground", segments=16, size=0.01)
    box = cube(scene, "box", size=0.002, location=(0.0, 0.0, 0.001))
    bake([ground, box], rays=128)
    alone = attribute_array(ground.data, "SHPRT_AO")[:, 0].copy()
    huge = grid(scene, "huge", segments=4, size=1e4, location=(0.0, 0.0, -0.01))
    result = bake([ground, box, huge], rays=128)
    beside = attribute_array(ground.data, "SHPRT_AO")[:, 0]
    assert not any("zero-area" in note for note in result.notes), result.notes
    assert alone.min() < 0.5, "the cube must shadow the grid"
    print(f"grid AO alone: mean {alone.mean():.4f} min {alone.min():.4f}; beside a 10 km plane: mean "
          f"{beside.mean():.4f} min {beside.min():.4f}; largest change {np.abs(beside - alone).max():.4f}")
    assert np.abs(beside - alone).max() < HUGE_NEIGHBOUR_AO_CHANGE

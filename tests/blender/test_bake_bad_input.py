"""Bad input: each case gives one clean error line naming the culprit and writes nothing; the repairable
cases (zero-area faces, negative scale, text occluders, --make-single-user) bake correctly.

CLI cases run ``python -m shprt_addon bake`` in a subprocess and expect exit status 2,
exactly one stderr line starting 'shprt:', which starts 'shprt: error:' (bpy prints
its own lines on stdout), no traceback, no --save or --report file, and the input
.blend unchanged.
"""

import hashlib
import math
import os

import bpy
import bmesh
import numpy as np
import pytest
from mathutils import Matrix

from shprt_addon.blender.scene.bake_inputs import BakeInputError
from bake_scenes import (T0_OPEN, attribute_array, bake, collection, cube, expected_open_transfer, grid, mesh_object,
                         read_json, reset_blender, run_cli, save_blend, snapshot, transfer_of, vertex_positions_world)

pytestmark = pytest.mark.blender

#: One float32 ulp at 1: stored values are float32 roundings of exact float64 answers.
FLOAT32_ATOL = float(np.finfo(np.float32).eps)


# --------------------------------------------------------------------------- one file of bad objects

@pytest.fixture(scope="module")
def bad_blend(addon, tmp_path_factory):
    """A .blend with a good grid and one object of each bad kind (built once for the CLI cases)."""
    scene = reset_blender()
    grid(scene, "good", segments=4)
    mesh_object(scene, "no_faces", [(0, 0, 0), (1, 0, 0), (1, 1, 0)], [], edges=[(0, 1), (1, 2)])
    nan = grid(scene, "nan_mesh", segments=2, location=(5, 0, 0))
    nan.data.vertices[0].co.x = float("nan")
    curve = bpy.data.curves.new("curve", 'CURVE')
    spline = curve.splines.new('BEZIER')
    spline.bezier_points.add(1)
    spline.bezier_points[1].co = (1, 0, 0)
    scene.collection.objects.link(bpy.data.objects.new("a_curve", curve))
    text = bpy.data.curves.new("text", 'FONT')
    text.body = "Hi"
    scene.collection.objects.link(bpy.data.objects.new("a_text", text))
    shared = cube(scene, "shared_a", size=0.5, location=(0, 3, 0))
    twin = bpy.data.objects.new("shared_b", shared.data)
    twin.location = (2, 3, 0)
    scene.collection.objects.link(twin)
    bad_occluder = grid(scene, "nan_occluder", segments=2, location=(9, 0, 0))
    bad_occluder.data.vertices[0].co.z = float("nan")
    scene.collection.objects.unlink(bad_occluder)
    collection(scene, "BadOccluders", [bad_occluder])
    return save_blend(tmp_path_factory.mktemp("bad") / "bad.blend")


def _digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _assert_clean_refusal(args, blend, tmp_path, *names):
    """Exit 2, one 'shprt: error:' line (and no other 'shprt:' line) naming every one of ``names``,
    no traceback, nothing written."""
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    before = _digest(blend) if os.path.isfile(blend) else None
    result = run_cli("bake", blend, *args, "--save", out, "--report", report)
    assert result.returncode == 2, result
    assert len(result.shprt_lines) == 1 and len(result.errors) == 1, result
    assert "Traceback" not in result.stderr, result
    for name in names:
        assert name in result.errors[0], (name, result.errors[0])
    assert not out.exists() and not report.exists()
    if before is not None:
        assert _digest(blend) == before
    return result.errors[0]


CLI_REFUSALS = [
    (["--objects", "no_faces"], ["'no_faces'", "no faces"]),
    (["--objects", "nan_mesh"], ["'nan_mesh'", "NaN"]),
    (["--objects", "good", "--occluders", "BadOccluders"], ["'nan_occluder'", "NaN"]),
    (["--objects", "a_curve"], ["'a_curve'", "not a mesh"]),
    (["--objects", "a_text"], ["'a_text'", "not a mesh"]),
    (["--objects", "shared_a"], ["'shared_a'", "'shared_b'", "Make Single User", "--make-single-user"]),
    (["--objects", "good", "--rays", "0"], ["rays", "got 0"]),
    (["--objects", "good", "--rays", "-5"], ["rays", "got -5"]),
    (["--objects", ""], ["no objects to bake"]),
    (["--objects", " , "], ["no objects to bake"]),
    (["--objects", "good,missing_one"], ["'missing_one'"]),
    (["--objects", "good", "--occluders", "NoSuchCollection"], ["'NoSuchCollection'"]),
    (["--objects", "good", "--seed", "-1"], ["seed", "-1"]),
    (["--objects", "good", "--hdri", "/nonexistent/sky.exr"], ["'/nonexistent/sky.exr'"]),
    (["--objects", "good", "--workers", "0"], ["--workers", "0"]),
]


@pytest.mark.parametrize("args, names", CLI_REFUSALS, ids=[" ".join(a) or "empty" for a, _ in CLI_REFUSALS])
def test_cli_refuses_bad_input_cleanly(bad_blend, tmp_path, args, names):
    """The CLI refuses this input with exit status 2 and one 'shprt: error:' line naming the culprit, and
    writes nothing (no --save file, no --report, the input .blend untouched)."""
    _assert_clean_refusal(args, bad_blend, tmp_path, *names)


@pytest.mark.parametrize("bands", ["0", "6"])
def test_cli_refuses_bad_band_counts_cleanly(bad_blend, tmp_path, bands):
    """--bands 0 and --bands 6 are refused like every other bad input: exit 2 and one 'shprt: error:' line
    naming bands, nothing written."""
    _assert_clean_refusal(["--objects", "good", "--bands", bands], bad_blend, tmp_path, "bands")


def test_cli_refuses_a_missing_blend_file(tmp_path):
    """A .blend path that does not exist is named in the one error line (exit 2, nothing written)."""
    missing = str(tmp_path / "no_such_file.blend")
    _assert_clean_refusal([], missing, tmp_path, missing)


def test_cli_refuses_a_scene_without_visible_meshes(scene, tmp_path):
    """Without --objects the CLI bakes every visible mesh; a scene whose only mesh is hidden (and which has a
    curve) has none, which is one clean error."""
    hidden = grid(scene, "hidden", segments=2)
    hidden.hide_set(True)
    curve = bpy.data.curves.new("c", 'CURVE')
    scene.collection.objects.link(bpy.data.objects.new("just_a_curve", curve))
    blend = save_blend(tmp_path / "nothing.blend")
    _assert_clean_refusal([], blend, tmp_path, "no objects to bake")


# --------------------------------------------------------------------------- in-process refusals

@pytest.mark.parametrize("kind", ["no_faces", "nan", "inf"])
def test_in_process_refusal_names_the_object_and_writes_nothing(scene, kind):
    """bake_objects raises a one-line BakeInputError naming the bad object and leaves every mesh (the good
    one included) exactly as it was. (Blender stores an infinite coordinate set from Python as FLT_MAX,
    which must count as infinite, not as a huge scene.)"""
    good = grid(scene, "good", segments=4)
    if kind == "no_faces":
        bad = mesh_object(scene, "bad", [(0, 0, 0), (1, 0, 0)], [], edges=[(0, 1)])
    else:
        bad = grid(scene, "bad", segments=2, location=(3, 0, 0))
        bad.data.vertices[4].co.y = float(kind)
    before = [snapshot(o.data) for o in (good, bad)]
    with pytest.raises(BakeInputError) as caught:
        bake([good, bad])
    assert "'bad'" in str(caught.value) and "\n" not in str(caught.value)
    assert [snapshot(o.data) for o in (good, bad)] == before


# --------------------------------------------------------------------------- zero-area faces

def _grid_with_degenerate_faces(scene):
    """A 4 x 4 grid (25 vertices) plus a zero-area triangle on 3 new collinear vertices floating above it and
    a zero-area sliver on two grid vertices and one new vertex on the line between them."""
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=4, y_segments=4, size=1.0)
    bm.verts.ensure_lookup_table()
    floating = [bm.verts.new((x, 0.1, 0.5)) for x in (-0.2, 0.0, 0.2)]
    bm.faces.new(floating)
    a, b = sorted(bm.verts[:25], key=lambda v: (v.co.y, v.co.x))[:2]      # two neighbours on the y = -1 edge
    middle = bm.verts.new((a.co + b.co) / 2)
    bm.faces.new([a, middle, b])
    mesh = bpy.data.meshes.new("degenerate")
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new("degenerate", mesh)
    scene.collection.objects.link(obj)
    return obj


def test_zero_area_faces_are_repaired_with_notes(scene):
    """Zero-area faces are ignored as occluders (a note counts the triangles); the 4 vertices that lie only on
    them get zero transfer and are counted in a note; every other vertex is unoccluded (T = A_l Y_lm(+Z))."""
    obj = _grid_with_degenerate_faces(scene)
    result = bake([obj], rays=64)
    assert any("2 zero-area triangle(s)" in note for note in result.notes), result.notes
    assert any("'degenerate'" in note and "4 element(s)" in note for note in result.notes), result.notes
    assert result.objects[0].degenerate == 4
    stored = transfer_of(obj.data)
    assert stored.shape == (29, 9)
    np.testing.assert_array_equal(stored[25:], 0.0)
    np.testing.assert_allclose(stored[:25], np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], (25, 9)),
                               rtol=0, atol=FLOAT32_ATOL)


def test_only_zero_area_faces_is_an_error(scene):
    """A bake whose every triangle has zero area has nothing to trace against: a clean BakeInputError, and
    nothing written."""
    obj = mesh_object(scene, "flat_line", [(0, 0, 0), (1, 0, 0), (2, 0, 0)], [(0, 1, 2)])
    before = snapshot(obj.data)
    with pytest.raises(BakeInputError, match="zero area"):
        bake([obj])
    assert snapshot(obj.data) == before


# --------------------------------------------------------------------------- negative scale

def _bracket_mesh(name):
    """An asymmetric, concave object: a floor with a tall block on its +X side and a low one at -Y."""
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=8, y_segments=8, size=1.0)
    bmesh.ops.create_cube(bm, size=1.0, matrix=Matrix.Translation((0.6, 0.2, 0.5)) @ Matrix.Diagonal((0.5, 1, 1, 1)))
    bmesh.ops.create_cube(bm, size=0.4, matrix=Matrix.Translation((-0.3, -0.6, 0.2)))
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    return mesh


#: Rays per vertex for the mirror comparison.
MIRROR_RAYS = 1024

#: Largest |Y_k| over the sphere for l <= 2: |Y20| = 0.315392 * 2 at the poles.
MAX_ABS_Y = 0.630783

#: T0 of one vertex is pi Y00 times a [0, 1] visible fraction, standard deviation
#: <= pi Y00 / (2 sqrt N); the two twins' estimates are independent (their random
#: frames differ), so their difference has sigma <= pi Y00 sqrt(2) / (2 sqrt N).
MIRROR_SIGMA = T0_OPEN * math.sqrt(2) / (2 * math.sqrt(MIRROR_RAYS))

#: Any T_k of one vertex averages pi V Y_k over N rays, a term within
#: [-pi max|Y|, pi max|Y|], so its sigma is <= pi max|Y| / sqrt(N); sqrt(2) for
#: the difference of the twins.
MIRROR_SIGMA_ANY = math.pi * MAX_ABS_Y * math.sqrt(2) / math.sqrt(MIRROR_RAYS)

#: The RMS over 304 corners of differences with sigma <= the bound is at most the
#: bound in expectation, with a relative spread of ~sqrt(2 / 304) = 8 %: 1.25 x is
#: over 3 spreads above it. A single corner may stray up to MAX_SIGMAS.
RMS_SLACK = 1.25
MAX_SIGMAS = 5.0


def test_negative_scale_gives_the_mirrored_transfer(scene):
    """An object mirrored by scale (-1, 1, 1) bakes as the mirror image of its twin: T0 at corresponding
    corners agrees within Monte Carlo bounds (RMS within RMS_SLACK sigma, every corner within MAX_SIGMAS), and
    the full transfer is the twin's with the x-odd coefficients (Y11, Y2-2, Y21) negated. Normals
    transformed without the mirror would point into the floor and darken everything."""
    original = bpy.data.objects.new("original", _bracket_mesh("original"))
    mirrored = bpy.data.objects.new("mirrored", _bracket_mesh("mirrored"))
    for obj in (original, mirrored):
        scene.collection.objects.link(obj)
    mirrored.scale = (-1, 1, 1)
    mirrored.location = (0, 0, 0)
    bpy.context.view_layer.update()
    np.testing.assert_allclose(vertex_positions_world(mirrored), vertex_positions_world(original) * [-1, 1, 1])
    bake([original], rays=MIRROR_RAYS)
    bake([mirrored], rays=MIRROR_RAYS)
    assert original.data["shprt"]["domain"] == mirrored.data["shprt"]["domain"] == 'CORNER'
    a, b = transfer_of(original.data).astype(np.float64), transfer_of(mirrored.data).astype(np.float64)
    assert a[:, 0].min() < 0.5 * T0_OPEN, "the object must shadow itself"
    difference = b[:, 0] - a[:, 0]
    assert np.sqrt(np.mean(difference ** 2)) <= RMS_SLACK * MIRROR_SIGMA
    assert np.abs(difference).max() <= MAX_SIGMAS * MIRROR_SIGMA
    flip = np.ones(9)
    flip[[3, 4, 7]] = -1
    full = b - a * flip
    assert np.sqrt(np.mean(full ** 2)) <= RMS_SLACK * MIRROR_SIGMA_ANY
    assert np.sqrt(np.mean((b - a) ** 2)) > 1.2 * RMS_SLACK * MIRROR_SIGMA_ANY, \
        "without the flip the twins must differ by more than the tolerance, or the flip check means nothing"


# --------------------------------------------------------------------------- non-mesh objects

def test_text_in_the_occluder_collection_casts_shadows(scene):
    """A text object cannot be baked but can occlude: in the occluder collection it darkens the grid under its
    letters (T0 well below the open value there), while with the group's occluders only the grid is
    unoccluded."""
    ground = grid(scene, "ground", segments=16, size=2.0)
    text_curve = bpy.data.curves.new("label", 'FONT')
    text_curve.body = "HH"
    text = bpy.data.objects.new("label", text_curve)
    text.location = (-0.7, -0.35, 0.15)
    occluders = collection(scene, "Occluders", [text])
    bake([ground], rays=256, occluder_scope="group")
    assert np.abs(transfer_of(ground.data)[:, 0] - T0_OPEN).max() <= FLOAT32_ATOL
    bake([ground], rays=256, occluders=occluders, occluder_scope="group")
    t0 = transfer_of(ground.data)[:, 0]
    # Letters 0.15 above the grid: the deepest point loses well over a third of its sky,
    # and a band of vertices under the strokes is visibly darker.
    assert t0.min() < 0.6 * T0_OPEN
    assert np.count_nonzero(t0 < 0.9 * T0_OPEN) >= 10
    assert "shprt" not in text_curve


def test_curve_named_for_baking_is_refused_in_process(scene):
    """bake_objects refuses a curve object with a one-line error naming it and saying to use the occluders."""
    curve = bpy.data.curves.new("c", 'CURVE')
    obj = bpy.data.objects.new("my_curve", curve)
    scene.collection.objects.link(obj)
    good = grid(scene, "good", segments=2)
    before = snapshot(good.data)
    with pytest.raises(BakeInputError, match=r"'my_curve'.*not a mesh.*occluders"):
        bake([good, obj])
    assert snapshot(good.data) == before


# --------------------------------------------------------------------------- linked duplicates

def _linked_pair_scene(scene):
    ground = grid(scene, "ground", segments=8, size=4.0)
    low = cube(scene, "low", size=1.0, location=(0, 0, 0.55))
    high = bpy.data.objects.new("high", low.data)
    high.location = (0, 0, 4.0)
    scene.collection.objects.link(high)
    return ground, low, high


def test_linked_duplicates_refused_then_made_single_user(scene, tmp_path):
    """Two objects sharing one mesh are refused (the message says Make Single User); with
    --make-single-user both bake, each into its own mesh with its own values: the cube resting near the
    ground has a much darker bottom than its twin high above."""
    _linked_pair_scene(scene)
    blend = save_blend(tmp_path / "linked.blend")
    _assert_clean_refusal(["--objects", "low,high"], blend, tmp_path, "'low'", "'high'", "Make Single User")
    out = tmp_path / "out.blend"
    made = run_cli("bake", blend, "--objects", "ground,low,high", "--make-single-user", "--rays", 128, "--save", out)
    assert made.returncode == 0, made
    assert any("made single-user" in line for line in made.shprt_lines), made
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    low, high = bpy.data.objects["low"], bpy.data.objects["high"]
    assert low.data != high.data
    bottom = [p.index for p in low.data.polygons if p.normal.z < -0.5][0]
    corners = list(low.data.polygons[bottom].loop_indices)
    low_t0 = attribute_array(low.data, "SHPRT_T0")[corners, 0]
    high_t0 = attribute_array(high.data, "SHPRT_T0")[corners, 0]
    assert high_t0.min() > 0.5 * T0_OPEN and low_t0.max() < 0.3 * T0_OPEN
    assert low.data["shprt"]["geometry_hash"] != high.data["shprt"]["geometry_hash"]


def test_linked_duplicates_in_process(scene):
    """In process: refused with a BakeInputError naming both objects and writing nothing; with
    make_single_user=True each object gets its own mesh and its own bake."""
    ground, low, high = _linked_pair_scene(scene)
    before = snapshot(low.data)
    with pytest.raises(BakeInputError, match=r"'low'.*'high'.*single-user"):
        bake([ground, low])
    assert snapshot(low.data) == before
    result = bake([ground, low, high], make_single_user=True)
    assert low.data != high.data and low.data.users == 1 and high.data.users == 1
    assert not np.array_equal(transfer_of(low.data), transfer_of(high.data))
    assert any("made single-user" in n for n in result.notes)


def test_an_object_named_twice_is_refused_by_the_cli_and_baked_once_by_the_api(scene, tmp_path):
    """--objects good,good is refused in one line naming it, as --lights Sun,Sun is (a repeated name is a
    slip), writing nothing; the bake itself, given one object twice (a script's list), bakes it once: its
    attributes are SHPRT_T0 ... (not SHPRT_T0.001 from a second staging on the same mesh), the result lists
    it once, and its lone grid is unoccluded."""
    good = grid(scene, "good", segments=4)
    blend = save_blend(tmp_path / "twice.blend")
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    result = run_cli("bake", blend, "--objects", "good,good", "--rays", 16, "--save", out, "--report", report)
    assert result.returncode == 2 and len(result.errors) == 1 and len(result.shprt_lines) == 1, result
    assert "--objects" in result.errors[0] and "'good' twice" in result.errors[0], result.errors
    assert not out.exists() and not report.exists()
    baked = bake([good, good], rays=16)
    assert [o.name for o in baked.objects] == ["good"]
    assert sorted(a.name for a in good.data.attributes if a.name.startswith("SHPRT_")) == \
        ["SHPRT_AO", "SHPRT_T0", "SHPRT_T1", "SHPRT_T2"]
    np.testing.assert_allclose(transfer_of(good.data),
                               np.broadcast_to(expected_open_transfer([[0, 0, 1]])[0], (25, 9)),
                               rtol=0, atol=FLOAT32_ATOL)


def test_collection_instance_in_the_occluders_casts_shadows(scene):
    """An empty instancing a collection (whose cube is in no scene collection) casts the cube's shadow from
    the occluder collection: the grid under it is as dark as under a real cube there, bit for bit."""
    ground = grid(scene, "ground", segments=8, size=2.0)
    source = bpy.data.collections.new("Source")
    source.objects.link(bpy.data.objects.new("instanced_cube", cube(scene, "real_cube", size=0.6).data.copy()))
    instancer = bpy.data.objects.new("instancer", None)
    instancer.instance_type = 'COLLECTION'
    instancer.instance_collection = source
    instancer.location = (0, 0, 0.45)
    real = bpy.data.objects["real_cube"]
    real.location = (0, 0, 0.45)
    scene.collection.objects.unlink(real)
    bake([ground], rays=128, occluders=collection(scene, "Real", [real]))
    with_real = transfer_of(ground.data).copy()
    bake([ground], rays=128, occluders=collection(scene, "Instances", [instancer]))
    with_instance = transfer_of(ground.data)
    assert with_instance[:, 0].min() < 0.5 * T0_OPEN
    assert np.array_equal(with_instance, with_real)


def test_without_objects_the_cli_leaves_out_what_cannot_hold_a_bake_with_a_note(scene, tmp_path):
    """The default set (no --objects) is the visible meshes that can hold a bake: a mesh with no faces
    (a helper edge) is left out with a note naming it instead of failing the whole bake; named with
    --objects it is refused as before. The other objects are baked."""
    grid(scene, "ground", segments=2)
    edge = bpy.data.meshes.new("edge")
    edge.from_pydata([(0, 0, 1), (1, 0, 1)], [(0, 1)], [])
    scene.collection.objects.link(bpy.data.objects.new("helper", edge))
    blend = save_blend(tmp_path / "helper.blend")
    result = run_cli("bake", blend, "--rays", 8, "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    report = read_json(tmp_path / "r.json")
    assert [o["name"] for o in report["objects"]] == ["ground"]
    assert any("not baked" in n and "'helper'" in n for n in report["notes"]), report["notes"]
    assert any("'helper'" in line for line in result.stderr.splitlines() if "note:" in line)
    named = run_cli("bake", blend, "--objects", "helper", "--rays", 8, "--report", tmp_path / "named.json")
    assert named.returncode == 2 and "'helper' has no faces" in named.stderr, named

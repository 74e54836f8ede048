"""The baked attributes as docs/INTERFACE.md fixes them: names, types, layout, domain, metadata.

Known answers come from convex objects baked alone: nothing occludes a point of a
convex polyhedron in its normal's hemisphere (the polyhedron lies below every
vertex's tangent plane), and the estimator is exact when nothing is occluded, so
every T is A_l Y_lm(n) to float32 rounding.
"""

import datetime
import math
import re

import bpy
import numpy as np
import pytest

import shprt_addon
from bake_scenes import (AO_DIVISOR, attribute_array, bake, corner_vertices, cube, expected_open_transfer, grid,
                         snapshot, transfer_of, uv_sphere)

pytestmark = pytest.mark.blender

#: One float32 ulp at 1. The stored values are float32 roundings (half an ulp of
#: values <= 0.89) of float64 results whose own error is ~1e-15.
FLOAT32_ATOL = float(np.finfo(np.float32).eps)

#: SHPRT_AO is T0 / (sqrt(pi) / 2) stored as float32; docs/INTERFACE.md spells the
#: divisor 0.886227, 8.4e-8 relative from sqrt(pi) / 2. Both roundings together
#: are below 2.5e-7 relative.
AO_RTOL = 2.5e-7


def _sphere_normals(obj):
    normals = np.empty(len(obj.data.vertices) * 3, np.float32)
    obj.data.vertices.foreach_get("normal", normals)
    return normals.reshape(-1, 3).astype(np.float64)


def test_attribute_names_types_alpha_and_domains(scene):
    """A bake of a smooth sphere and a flat cube writes SHPRT_T0..T2 and SHPRT_AO, FLOAT_COLOR,
    alpha exactly 1; POINT domain on the smooth mesh, CORNER on the flat one (its corners split)."""
    sphere = uv_sphere(scene)
    box = cube(scene, location=(4, 0, 0))
    bake([sphere, box])
    for obj, domain, count in ((sphere, 'POINT', len(sphere.data.vertices)), (box, 'CORNER', len(box.data.loops))):
        names = sorted(a.name for a in obj.data.attributes if a.name.startswith("SHPRT_"))
        assert names == ["SHPRT_AO", "SHPRT_T0", "SHPRT_T1", "SHPRT_T2"], (obj.name, names)
        for name in names:
            attribute = obj.data.attributes[name]
            assert attribute.data_type == 'FLOAT_COLOR', (obj.name, name, attribute.data_type)
            assert attribute.domain == domain, (obj.name, name, attribute.domain)
            assert name in obj.data.color_attributes
            values = attribute_array(obj.data, name)
            assert values.shape == (count, 4)
            assert np.all(values[:, 3] == 1.0), (obj.name, name)


def test_coefficient_layout_on_an_isolated_sphere(scene):
    """SHPRT_Tj holds coefficients (3j, 3j+1, 3j+2) in R, G, B: on an isolated convex sphere each equals
    A_l Y_lm(n) of that index, with Y1-1 ~ y, Y10 ~ z, Y11 ~ x (a swapped channel would fail)."""
    sphere = uv_sphere(scene, segments=12, rings=6)
    bake([sphere], rays=32)
    expected = expected_open_transfer(_sphere_normals(sphere), 3)
    for j in range(3):
        rgb = attribute_array(sphere.data, f"SHPRT_T{j}")[:, :3]
        np.testing.assert_allclose(rgb, expected[:, 3 * j:3 * j + 3], rtol=0, atol=FLOAT32_ATOL,
                                   err_msg=f"SHPRT_T{j}")


@pytest.mark.parametrize("bands, attributes", [(1, 1), (2, 2), (3, 3), (4, 6), (5, 9)])
def test_band_count_sets_attribute_count_and_padding(scene, bands, attributes):
    """bands**2 coefficients fill ceil(bands**2 / 3) attributes SHPRT_T0 ..., in index order, the unused
    trailing channels 0; each coefficient is A_l Y_lm(n) on an isolated sphere (bands 4, 5 included)."""
    sphere = uv_sphere(scene, segments=12, rings=6)
    bake([sphere], bands=bands, rays=32)
    names = sorted((a.name for a in sphere.data.attributes if re.fullmatch(r"SHPRT_T\d+", a.name)),
                   key=lambda n: int(n[7:]))
    assert names == [f"SHPRT_T{j}" for j in range(attributes)]
    stored = np.concatenate([attribute_array(sphere.data, n)[:, :3] for n in names], axis=1)
    expected = expected_open_transfer(_sphere_normals(sphere), bands)
    count = bands * bands
    np.testing.assert_allclose(stored[:, :count], expected, rtol=0, atol=FLOAT32_ATOL)
    assert np.all(stored[:, count:] == 0.0)
    assert sphere.data["shprt"]["bands"] == bands


def test_ao_is_t0_over_0886227(scene):
    """SHPRT_AO's R, G and B all equal T0 / 0.886227, on a scene where AO varies (a cube shadowing a grid)."""
    ground = grid(scene, segments=12)
    box = cube(scene, size=0.6, location=(0, 0, 0.5))
    bake([ground, box])
    for obj in (ground, box):
        t0 = attribute_array(obj.data, "SHPRT_T0")[:, 0].astype(np.float64)
        ao = attribute_array(obj.data, "SHPRT_AO")
        assert np.ptp(t0) > 0.3, "the scene should make AO vary"
        for channel in range(3):
            np.testing.assert_allclose(ao[:, channel], t0 / AO_DIVISOR, rtol=AO_RTOL, atol=0)


def test_cube_corners_get_their_face_normals_transfer(scene):
    """CORNER domain: the 3 corners of each vertex of an isolated flat cube get the transfer of their own
    face's normal, A_l Y_lm(n_face) exactly (outward faces of a convex object are unoccluded); so
    the corner facing +Z gets A_l Y_lm(+Z), which differs from the other two."""
    box = cube(scene)
    bake([box], rays=16)
    mesh = box.data
    assert mesh.attributes["SHPRT_T0"].domain == 'CORNER'
    face_of_corner = np.empty(len(mesh.loops), np.int64)
    for polygon in mesh.polygons:
        face_of_corner[polygon.loop_start:polygon.loop_start + polygon.loop_total] = polygon.index
    face_normals = np.array([p.normal[:] for p in mesh.polygons])
    stored = transfer_of(mesh)
    np.testing.assert_allclose(stored, expected_open_transfer(face_normals[face_of_corner]), rtol=0,
                               atol=FLOAT32_ATOL)
    up = expected_open_transfer([[0, 0, 1]])[0]
    vertices = corner_vertices(mesh)
    for v in range(len(mesh.vertices)):
        corners = np.flatnonzero(vertices == v)
        assert len(corners) == 3
        facing_up = [c for c in corners if face_normals[face_of_corner[c], 2] > 0.5]
        if mesh.vertices[v].co.z > 0:
            assert len(facing_up) == 1
            np.testing.assert_allclose(stored[facing_up[0]], up, rtol=0, atol=FLOAT32_ATOL)
        assert len({tuple(stored[c]) for c in corners}) == 3, "the 3 corners of a vertex must differ"


def test_metadata_custom_property(scene):
    """mesh['shprt'] records bands, rays, seed, sampler, version, domain, an ISO UTC baked_at and a
    geometry_hash that is the same for an unchanged re-bake and different once the object moves."""
    sphere = uv_sphere(scene)
    box = cube(scene, location=(3, 0, 0))
    before = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0)
    bake([sphere, box], bands=2, rays=48, seed=7, sampler="sobol")
    for obj, domain in ((sphere, 'POINT'), (box, 'CORNER')):
        meta = obj.data["shprt"].to_dict()
        assert meta["bands"] == 2 and meta["rays"] == 48 and meta["seed"] == 7
        assert meta["sampler"] == "sobol"
        assert meta["version"] == shprt_addon.__version__
        assert meta["domain"] == domain
        baked_at = datetime.datetime.fromisoformat(meta["baked_at"])
        assert baked_at.tzinfo is not None and before <= baked_at <= datetime.datetime.now(datetime.timezone.utc)
        assert re.fullmatch(r"[0-9a-f]{16}", meta["geometry_hash"])
    first = sphere.data["shprt"]["geometry_hash"]
    bake([sphere], seed=3)
    assert sphere.data["shprt"]["geometry_hash"] == first, "same geometry, same hash"
    sphere.location.x += 0.25
    bpy.context.view_layer.update()
    bake([sphere])
    assert sphere.data["shprt"]["geometry_hash"] != first, "a moved object must get a new hash"


def test_attributes_survive_save_and_reload_bit_exactly(scene, tmp_path):
    """save_as_mainfile + open_mainfile keep every SHPRT_ attribute bit-exact, with its domain, type and
    the metadata."""
    ground = grid(scene, segments=8)
    box = cube(scene, size=0.5, location=(0, 0, 0.4))
    bake([ground, box])
    before = {o.name: snapshot(o.data) for o in (ground, box)}
    path = str(tmp_path / "baked.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    for name, snap in before.items():
        after = snapshot(bpy.data.objects[name].data)
        shprt = {k: v for k, v in snap["attributes"].items() if k.startswith("SHPRT_")}
        assert len(shprt) == 4
        for key, value in shprt.items():
            assert after["attributes"][key] == value, (name, key)
        assert after["metadata"] == snap["metadata"]


def test_active_and_render_color_attribute_unchanged(scene):
    """A bake leaves the user's active and render color attribute as they were: a user attribute stays
    active across a first bake and a re-bake, and SHPRT_AO chosen for viewing stays active."""
    ground = grid(scene, segments=4)
    colors = ground.data.color_attributes
    colors.new("Col", 'BYTE_COLOR', 'CORNER')
    colors.new("Other", 'FLOAT_COLOR', 'POINT')
    colors.active_color_name = "Col"
    colors.default_color_name = "Other"
    bake([ground])
    assert (colors.active_color_name, colors.default_color_name) == ("Col", "Other")
    bake([ground])
    assert (colors.active_color_name, colors.default_color_name) == ("Col", "Other")
    colors.active_color_name = "SHPRT_AO"
    bake([ground])
    assert (colors.active_color_name, colors.default_color_name) == ("SHPRT_AO", "Other")


def test_bake_makes_no_attribute_active_on_a_mesh_without_colors(scene):
    """A mesh with no color attribute has no active or render color; a bake must not make SHPRT_T0 (signed
    transfer data) the active or render color attribute behind the user's back."""
    ground = grid(scene, segments=4)
    colors = ground.data.color_attributes
    assert (colors.active_color_name, colors.default_color_name) == ("", "")
    bake([ground])
    assert (colors.active_color_name, colors.default_color_name) == ("", "")


def test_bake_and_clear_operators(scene):
    """shprt.bake bakes the selected meshes with the scene's settings (scene.shprt.bands) and shprt.clear
    removes every SHPRT_ attribute and the metadata, and nothing else."""
    ground = grid(scene, segments=4)
    ground.data.color_attributes.new("Col", 'BYTE_COLOR', 'CORNER')
    scene.shprt.bands = 2
    scene.shprt.rays = 32
    ground.select_set(True)
    bpy.context.view_layer.objects.active = ground
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert sorted(a.name for a in ground.data.attributes if a.name.startswith("SHPRT_")) == \
        ["SHPRT_AO", "SHPRT_T0", "SHPRT_T1"]
    assert ground.data["shprt"]["bands"] == 2 and ground.data["shprt"]["rays"] == 32
    np.testing.assert_allclose(transfer_of(ground.data, 2), expected_open_transfer([[0, 0, 1]] * 25, 2),
                               rtol=0, atol=FLOAT32_ATOL)
    assert bpy.ops.shprt.clear() == {'FINISHED'}
    assert not [a.name for a in ground.data.attributes if a.name.startswith("SHPRT_")]
    assert "shprt" not in ground.data
    assert "Col" in ground.data.color_attributes

"""``--light-centre object``: each baked object sees the scene's point, spot and area lights from its
own centre (a light per object, stored on its mesh); the report, the preview, the glTF export and
the live re-projection use it. Known answers: a point light between two far-apart spheres."""

import json
import math

import bpy
import numpy as np
import pytest

from bake_scenes import bake, grid, render_exact_exr, save_blend, transfer_of, uv_sphere
from light_scenes import add_light
from shprt_addon.blender.scene.light_sources import light_source
from shprt_addon.blender.scene.light_store import store_light, stored_light
from shprt_addon.blender.scene.object_lights import (OBJECT_LIGHT_KEY, has_object_light, object_light,
                                                      object_light_sources, offset_name)
from shprt_addon.core.lights.sources import project_light_source
from shprt_addon.core.sh.basis import sh_basis
from shprt_addon.core.sh.rotation import sh_rotation_matrix

pytestmark = pytest.mark.blender

#: The lamp's cap seen from a sphere 10 m away is 0.1 / 10 rad wide: its band-1 coefficients are
#: exactly along Y_1m(direction) (a zonal function's), up to float64 rounding through JSON.
DIRECTION_TOLERANCE = 1e-9
#: Stored on meshes and scenes as float32 (ID properties keep float64; scene.shprt float32).
STORED = 1e-6
#: The render's emission pixel against numpy (test_preview.py's PIXEL_TOLERANCE: float32, box filter).
PIXEL_TOLERANCE = 2e-3
LAMP = (0.0, 0.0, 2.0)
LEFT, RIGHT = (-10.0, 0.0, 0.0), (10.0, 0.0, 0.0)


def band_one_direction(coefficients):
    """Unit direction whose Y_1m the band-1 coefficients (rows 1..3, red) are proportional to."""
    band = np.asarray(coefficients, dtype=np.float64)[1:4, 0]
    axes = sh_basis(np.eye(3), 2)[:, 1:4]          # Y_1m of +X, +Y, +Z: a linear map of the direction
    d = np.linalg.solve(axes.T, band)
    return d / np.linalg.norm(d)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def two_spheres_blend(path):
    from bake_scenes import reset_blender
    scene = reset_blender()
    uv_sphere(scene, "left", radius=0.5, location=LEFT)
    uv_sphere(scene, "right", radius=0.5, location=RIGHT)
    add_light(scene, 'POINT', "Lamp", location=LAMP, energy=1000.0, shadow_soft_size=0.1)
    return save_blend(path)


@pytest.fixture(scope="module")
def spheres_blend(tmp_path_factory):
    return two_spheres_blend(tmp_path_factory.mktemp("centres") / "two_spheres.blend")


def _bake(cli, blend, tmp_path, centre):
    report, glb = tmp_path / f"{centre}.json", tmp_path / f"{centre}.glb"
    run = cli("bake", blend, "--objects", "left,right", "--rays", "16", "--lights", "Lamp", "--window", "none",
              "--light-centre", centre, "--report", report, "--gltf", glb)
    assert run.returncode == 0, run.stderr
    return json.loads(report.read_text()), glb, run.stderr


def test_each_object_sees_the_lamp_from_its_own_centre(cli, spheres_blend, tmp_path):
    """Object centre: each sphere's light points at the lamp from that sphere, and its angle from
    distant is measured over that sphere alone; group centre: one light, straight up, for both."""
    data, _, stderr = _bake(cli, spheres_blend, tmp_path, "object")
    assert data["light_centre"] == "object"
    objects = {o["name"]: o for o in data["objects"]}
    for name, where in (("left", LEFT), ("right", RIGHT)):
        own = objects[name]
        np.testing.assert_allclose(own["light_centre"], where, atol=1e-6)
        (lamp,) = own["light_sources"]
        np.testing.assert_allclose(band_one_direction(lamp["coefficients"]), unit(np.subtract(LAMP, where)),
                                   atol=DIRECTION_TOLERANCE)
        assert lamp["angle_from_distant"] < 5.0              # a 0.5 m sphere 10 m from the lamp
        np.testing.assert_allclose(own["light"], lamp["coefficients"], atol=0)   # no world: the lamp alone
    # the scene-wide (group) light still points straight up from the middle, far from distant
    (group,) = data["light_sources"]
    np.testing.assert_allclose(band_one_direction(group["coefficients"]), [0, 0, 1], atol=DIRECTION_TOLERANCE)
    assert group["angle_from_distant"] > 60.0 and "group's centre" in group["warning"]
    assert "warning: object" not in stderr                  # each object's own view is near distant

    plain, _, _ = _bake(cli, spheres_blend, tmp_path, "group")
    assert plain["light_centre"] == "group"
    assert all("light_sources" not in o for o in plain["objects"])
    np.testing.assert_allclose(plain["light"], data["light"], atol=0)


def test_gltf_meshes_carry_their_own_light_in_gltf_frame(cli, spheres_blend, tmp_path):
    from gltf_files import Glb
    data, glb_path, _ = _bake(cli, spheres_blend, tmp_path, "object")
    glb = Glb(glb_path)
    to_gltf = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    by_name = {m["name"]: m.get("extras", {}) for m in glb.json["meshes"]}
    for o in data["objects"]:
        extras = by_name[o["name"]]
        turned = sh_rotation_matrix(to_gltf, 3) @ np.array(o["light"])
        np.testing.assert_allclose(extras["shprt_light"], turned, rtol=1e-5, atol=1e-6 * abs(turned[0, 0]))
        (source,) = extras["shprt_light_sources"]
        assert (source["name"], source["type"], source["enabled"], source["factor"]) == ("Lamp", "POINT", True, 1.0)
        assert not any(k.startswith("shprt_light_offset") for k in extras)    # the preview's, not the file's
    _, group_glb, _ = _bake(cli, spheres_blend, tmp_path, "group")
    assert all("shprt_light" not in m.get("extras", {}) for m in Glb(group_glb).json["meshes"])


def test_a_stale_mesh_exports_without_its_blender_side_light(scene, gltf_hooks, cli, spheres_blend, tmp_path):
    """Baked with object centres, then 'right' moved: both go stale and are exported without their bake;
    its Blender-frame record and preview offsets (mesh['shprt_light'], shprt_light_offset_L*) were
    copied into its glTF extras by export_extras all the same."""
    from gltf_files import Glb, export_gltf
    baked, glb_path = tmp_path / "object.blend", tmp_path / "moved.glb"
    run = cli("bake", spheres_blend, "--objects", "left,right", "--rays", "16", "--lights", "Lamp",
              "--light-centre", "object", "--save", baked)
    assert run.returncode == 0, run.stderr
    bpy.ops.wm.open_mainfile(filepath=str(baked))
    bpy.data.objects["right"].location.z += 1.0
    bpy.context.view_layer.update()
    assert export_gltf(glb_path) == {'FINISHED'}
    extras = {m["name"]: m.get("extras", {}) for m in Glb(glb_path).json["meshes"]}
    for name in ("right", "left"):           # 'left' too: 'right' casts shadows on it
        assert not [k for k in extras[name] if k.startswith("shprt")], (name, sorted(extras[name]))


def test_bad_light_centre_is_one_line_exit_2(cli, spheres_blend, tmp_path):
    run = cli("bake", spheres_blend, "--objects", "left", "--rays", "16", "--light-centre", "mesh",
              "--report", tmp_path / "r.json")
    assert run.returncode == 2 and "--light-centre" in run.stderr
    assert not (tmp_path / "r.json").exists()
    job = tmp_path / "job.npz"
    run = cli("bake", spheres_blend, "--objects", "left", "--rays", "16", "--light-centre", "object",
              "--export-job", job)
    errors = [line for line in run.stderr.splitlines() if line.startswith("shprt: error:")]
    assert run.returncode == 2 and len(errors) == 1 and "--light-centre object" in errors[0]
    assert not job.exists()


# --------------------------------------------------------------------------- the Blender side

def planes_and_lamp(scene):
    """Two open planes far apart (unoccluded: every vertex has the same transfer) and a lamp above
    neither: each plane's own light differs from the group's and from the other's."""
    left = grid(scene, "left", segments=2, size=1.0, location=(-4.0, 0.0, 0.0))
    right = grid(scene, "right", segments=2, size=1.0, location=(2.0, 0.0, 0.0))
    lamp = add_light(scene, 'POINT', "Lamp", location=(0.0, 0.0, 3.0), energy=500.0, shadow_soft_size=0.05)
    store_light(scene, np.full((9, 3), 0.05), "a grey world")
    scene.shprt.light_centre = 'OBJECT'
    return left, right, lamp


def test_project_lights_with_object_centres_stores_a_light_per_mesh(scene):
    left, right, lamp = planes_and_lamp(scene)
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    group = stored_light(scene)
    for obj, centre in ((left, (-4, 0, 0)), (right, (2, 0, 0))):
        assert OBJECT_LIGHT_KEY in obj.data
        (own,) = object_light_sources(obj.data)
        expected = project_light_source(light_source(lamp), centre, 3)
        np.testing.assert_allclose(own["coefficients"], expected, rtol=1e-12)
        np.testing.assert_allclose(object_light(scene, obj.data), 0.05 + expected, rtol=STORED, atol=STORED)
        offset = np.array([obj.data[offset_name(k)] for k in range(9)])
        np.testing.assert_allclose(offset, object_light(scene, obj.data) - group, rtol=STORED, atol=STORED)
    # toggling the lamp off re-sums every object: each shows the world alone
    scene.shprt.light_sources["Lamp"].enabled = False
    for obj in (left, right):
        np.testing.assert_allclose(object_light(scene, obj.data), np.full((9, 3), 0.05), atol=STORED)
    scene.shprt.light_sources["Lamp"].enabled = True
    # back to the group centre: the meshes lose their own light
    scene.shprt.light_centre = 'GROUP'
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    assert OBJECT_LIGHT_KEY not in left.data and offset_name(0) not in right.data


def test_a_moved_lamp_is_projected_again_from_each_objects_centre(scene):
    from shprt_addon.blender.preview.live_lights import refresh_light_sources
    left, right, lamp = planes_and_lamp(scene)
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    lamp.location = (1.0, 1.0, 2.0)
    bpy.context.view_layer.update()
    assert refresh_light_sources(scene, {"Lamp"}) == ["Lamp"]
    for obj, centre in ((left, (-4, 0, 0)), (right, (2, 0, 0))):
        (own,) = object_light_sources(obj.data)
        np.testing.assert_allclose(own["coefficients"], project_light_source(light_source(lamp), centre, 3),
                                   rtol=1e-12)


def test_preview_render_shades_each_object_with_its_own_light(scene, tmp_path):
    """Cycles renders the SHPRT Preview material of each plane as T . L_own / pi x 0.8, where L_own
    is that plane's own light (Object attributes), not the scene's (the group's)."""
    from shprt_addon.blender.preview.material import preview_material, update_preview_light
    left, right, _ = planes_and_lamp(scene)
    bake([left, right], rays=64)
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    update_preview_light(stored_light(scene))
    for obj in (left, right):
        obj.data.materials.append(preview_material())
    camera = bpy.data.objects.new("top", bpy.data.cameras.new("top"))
    camera.data.type, camera.data.ortho_scale = 'ORTHO', 0.5
    scene.collection.objects.link(camera)
    scene.camera = camera
    shown = {}
    for obj, x in ((left, -4.0), (right, 2.0)):
        camera.location = (x, 0.0, 5.0)
        shown[obj.name] = render_exact_exr(scene, tmp_path / f"{obj.name}.exr", 9, 9)[4, 4, :3]
        t = transfer_of(obj.data)[4]                         # the middle vertex (all alike: open plane)
        expected = t @ object_light(scene, obj.data) / math.pi * 0.8
        group = t @ stored_light(scene) / math.pi * 0.8
        assert not np.allclose(expected, group, rtol=0.05)   # the test can tell the two apart
        np.testing.assert_allclose(shown[obj.name], expected, rtol=PIXEL_TOLERANCE)


def test_objects_sharing_a_mesh_are_refused_by_name(scene):
    left, right, _ = planes_and_lamp(scene)
    twin = bpy.data.objects.new("twin", left.data)
    twin.location = (0.0, 5.0, 0.0)
    scene.collection.objects.link(twin)
    bpy.context.view_layer.update()
    with pytest.raises(RuntimeError, match="objects 'left', 'twin' share mesh 'left'"):
        bpy.ops.shprt.project_lights()
    assert OBJECT_LIGHT_KEY not in left.data and OBJECT_LIGHT_KEY not in right.data


def test_gltf_import_gives_each_mesh_its_own_light_back(scene, gltf_hooks, cli, spheres_blend, tmp_path):
    """Export -> import: each sphere's mesh gets its own light record again (Blender's frame), and
    its light (the scene's total with its own projections) is the report's, so the preview and a
    new export use it."""
    data, glb, _ = _bake(cli, spheres_blend, tmp_path, "object")
    assert bpy.ops.import_scene.gltf(filepath=str(glb)) == {'FINISHED'}
    for entry in data["objects"]:
        mesh = scene.objects[entry["name"]].data
        assert OBJECT_LIGHT_KEY in mesh and "shprt_light_sources" not in mesh.keys()
        (own,) = object_light_sources(mesh)
        (reported,) = entry["light_sources"]
        scale = abs(reported["coefficients"][0][0])
        np.testing.assert_allclose(own["coefficients"], reported["coefficients"], rtol=1e-6, atol=1e-7 * scale)
        np.testing.assert_allclose(object_light(scene, mesh), entry["light"], rtol=1e-5, atol=1e-6 * scale)
        offset = np.array([mesh[offset_name(k)] for k in range(9)])
        np.testing.assert_allclose(offset, object_light(scene, mesh) - stored_light(scene), atol=1e-6 * scale)


def test_a_mesh_light_without_a_name_is_imported_without_it_saying_so(scene, gltf_hooks, cli, spheres_blend,
                                                                      tmp_path, capfd):
    """A file whose mesh light source lacks its name: the mesh comes in without its own light and the
    warning says what is missing (it said only "'name'")."""
    gltf = tmp_path / "object.gltf"
    run = cli("bake", spheres_blend, "--objects", "left,right", "--rays", "16", "--lights", "Lamp",
              "--light-centre", "object", "--gltf", gltf)
    assert run.returncode == 0, run.stderr
    data = json.loads(gltf.read_text())
    left = next(m for m in data["meshes"] if m["name"] == "left")
    del left["extras"]["shprt_light_sources"][0]["name"]
    gltf.write_text(json.dumps(data))
    capfd.readouterr()
    assert bpy.ops.import_scene.gltf(filepath=str(gltf)) == {'FINISHED'}
    log = capfd.readouterr()
    lines = [line for line in (log.out + log.err).splitlines() if "imported without its own light" in line]
    assert lines and all("mesh 'left'" in line and "shprt_light_sources[0] has no name" in line for line in lines), \
        log.out + log.err
    assert not has_object_light(scene.objects["left"].data) and has_object_light(scene.objects["right"].data)

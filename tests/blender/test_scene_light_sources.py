"""Scene lights on the Blender side: reading light objects, which ones render, the stored
parts and their re-summing, and ``--lights`` through the command line."""

import json
import math

import bpy
import numpy as np
import pytest

from bake_scenes import save_blend, uv_sphere
from light_scenes import add_light, matrix_of
from world_scenes import constant_world
from shprt_addon.blender.scene.light_sources import (LightSelection, group_bounds_centre, light_renders,
                                                      light_source, scene_lights)
from shprt_addon.blender.scene.light_store import (resum_light, store_light, store_light_sources, stored_light,
                                                   stored_light_sources, stored_world_light)
from shprt_addon.core.lights.sources import project_light_source

pytestmark = pytest.mark.blender

#: Sums of the same float64 numbers in another order (and through JSON, which round-trips
#: float64 exactly) differ by rounding only.
ROUNDING = 1e-12
#: scene.shprt stores coefficients as Blender float properties: float32.
STORED_ROUNDING = 1e-6


def test_light_source_reads_every_setting_and_cycles_strength(scene):
    sun = add_light(scene, 'SUN', location=(1, 2, 3), rotation=(0.3, 0.2, 0.1), energy=2.0, angle=0.25,
                    color=(1.0, 0.5, 0.25), exposure=1.0)
    source = light_source(sun)
    assert source.type == "SUN" and source.angle == pytest.approx(0.25)
    np.testing.assert_allclose(source.strength, [4.0, 2.0, 1.0], rtol=1e-6)      # x 2^exposure
    np.testing.assert_allclose(source.matrix, matrix_of(sun), atol=1e-7)
    warm = add_light(scene, 'POINT', energy=10.0, use_temperature=True, temperature=3000.0, shadow_soft_size=0.3)
    expected = 10.0 * np.array(warm.data.temperature_color)
    np.testing.assert_allclose(light_source(warm).strength, expected, rtol=1e-6)
    spot = light_source(add_light(scene, 'SPOT', spot_size=0.7, spot_blend=0.4, shadow_soft_size=0.2,
                                  use_soft_falloff=False))
    assert (spot.spot_size, spot.spot_blend, spot.radius, spot.soft_falloff) == pytest.approx((0.7, 0.4, 0.2, False))
    area = light_source(add_light(scene, 'AREA', shape='ELLIPSE', size=2.0, size_y=0.5, spread=1.0))
    assert (area.shape, area.size, area.size_y, area.spread) == ("ELLIPSE", 2.0, 0.5, pytest.approx(1.0))


def test_only_lights_that_render_to_diffuse_count(scene):
    kept = add_light(scene, 'POINT', "kept")
    add_light(scene, 'POINT', "hidden for render").hide_render = True
    add_light(scene, 'POINT', "not diffuse").visible_diffuse = False
    portal = add_light(scene, 'AREA', "portal")
    portal.data.cycles.is_portal = True
    off = bpy.data.collections.new("off")
    scene.collection.children.link(off)
    off.hide_render = True
    in_off = add_light(scene, 'SUN', "in an unrendered collection")
    scene.collection.objects.unlink(in_off)
    off.objects.link(in_off)
    layer = bpy.context.view_layer
    assert [o.name for o in scene.objects if light_renders(o, layer)] == [kept.name]
    assert [s.name for s in scene_lights(scene)] == ["kept"]
    # named lights are taken as named, rendering or not
    assert [s.name for s in scene_lights(scene, LightSelection.parse("portal,kept"))] == ["kept", "portal"]
    with pytest.raises(ValueError, match="'nothing' is not a light object"):
        scene_lights(scene, LightSelection.parse("nothing"))


def test_lights_option_parses():
    assert (LightSelection.parse("all").world, LightSelection.parse("all").names) == (True, None)
    assert (LightSelection.parse("world").world, LightSelection.parse("world").names) == (True, [])
    assert (LightSelection.parse("none").world, LightSelection.parse("none").names) == (False, [])
    both = LightSelection.parse("Key, world,Fill")
    assert (both.world, both.names) == (True, ["Key", "Fill"])
    with pytest.raises(ValueError, match="--lights"):
        LightSelection.parse(",")


def test_toggling_and_factors_resum_the_stored_light_without_projecting(scene):
    world = np.arange(27, dtype=float).reshape(9, 3) / 10.0
    a, b = np.full((9, 3), 0.5), np.linspace(-1, 1, 27).reshape(9, 3)
    store_light(scene, world, "world")
    store_light_sources(scene, [{"name": "A", "type": "SUN", "coefficients": a},
                                {"name": "B", "type": "AREA", "coefficients": b}])
    np.testing.assert_allclose(stored_light(scene), world + a + b, atol=STORED_ROUNDING)
    sources = scene.shprt.light_sources
    sources["A"].enabled = False                       # the property's update re-sums
    np.testing.assert_allclose(stored_light(scene), world + b, atol=STORED_ROUNDING)
    sources["B"].factor = -1.0                         # subtracting a light
    np.testing.assert_allclose(stored_light(scene), world - b, atol=STORED_ROUNDING)
    sources["A"].enabled = True
    sources["B"].factor = 1.0
    np.testing.assert_allclose(stored_light(scene), world + a + b, atol=STORED_ROUNDING)
    np.testing.assert_allclose(stored_world_light(scene), world, atol=STORED_ROUNDING)
    # a new world keeps the sources; re-storing the sources keeps toggles and factors by name
    sources["B"].factor = 2.0
    store_light(scene, 2 * world, "world again")
    np.testing.assert_allclose(stored_light(scene), 2 * world + a + 2 * b, atol=STORED_ROUNDING)
    store_light_sources(scene, [{"name": "B", "type": "AREA", "coefficients": b}])
    assert [(s["name"], s["factor"]) for s in stored_light_sources(scene)] == [("B", 2.0)]
    np.testing.assert_allclose(stored_light(scene), 2 * world + 2 * b, atol=STORED_ROUNDING)


def test_sources_of_more_bands_widen_the_total(scene):
    store_light(scene, np.ones((4, 3)), "2-band world")
    store_light_sources(scene, [{"name": "S", "type": "SUN", "coefficients": np.ones((9, 3))}])
    total = stored_light(scene)
    assert total.shape == (9, 3)
    np.testing.assert_allclose(total[:4], 2.0)
    np.testing.assert_allclose(total[4:], 1.0)


def test_refuses_non_finite_source(scene):
    store_light(scene, np.ones((9, 3)), "world")
    bad = np.ones((9, 3))
    bad[3, 1] = math.nan
    with pytest.raises(ValueError, match="light 'S'"):
        store_light_sources(scene, [{"name": "S", "type": "SUN", "coefficients": bad}])


def test_group_bounds_centre(scene):
    a = uv_sphere(scene, "a", radius=0.5, location=(0, 0, 0))
    b = uv_sphere(scene, "b", radius=0.5, location=(4, 2, 0))
    bpy.context.view_layer.update()
    np.testing.assert_allclose(group_bounds_centre([a, b]), [2.0, 1.0, 0.0], atol=1e-6)


# --------------------------------------------------------------------------- the command line

def build_lamp_blend(path):
    """A sphere and a plane under a grey world, a sun, a point light and an area light, saved to ``path``."""
    from bake_scenes import grid, reset_blender
    scene = reset_blender()
    uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0.5))
    grid(scene, "floor", size=6.0)
    constant_world(scene, (0.2, 0.3, 0.4))
    add_light(scene, 'SUN', "Sun", rotation=(0.5, 0.2, 0), energy=2.0, angle=0.1)
    add_light(scene, 'POINT', "Lamp", location=(1, 1, 4), energy=500.0, shadow_soft_size=0.2)
    add_light(scene, 'AREA', "Panel", location=(0, -1, 5), energy=300.0, size=2.0)
    return save_blend(path)


@pytest.fixture(scope="module")
def lamp_blend(tmp_path_factory):
    return build_lamp_blend(tmp_path_factory.mktemp("lights") / "lamps.blend")


def test_project_env_json_has_the_sources_and_their_total(cli, lamp_blend, tmp_path):
    out = tmp_path / "all.json"
    run = cli("project-env", "--scene", lamp_blend, "--json", out, "--window", "none")
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    assert [(s["name"], s["type"]) for s in data["sources"]] == [("Lamp", "POINT"), ("Panel", "AREA"), ("Sun", "SUN")]
    world = json.loads(_project(cli, lamp_blend, tmp_path, "world"))
    assert world["sources"] == []
    total = np.array(world["coefficients"]) + sum(np.array(s["coefficients"]) for s in data["sources"])
    np.testing.assert_allclose(data["coefficients"], total, atol=ROUNDING)
    assert all("angle_from_distant" in s for s in data["sources"])


def _project(cli, blend, tmp_path, lights):
    # --window none: the parts are compared as projected (the default automatic window is chosen per
    # run, on each run's own total, so windowed runs need not add up).
    out = tmp_path / f"{lights}.json"
    run = cli("project-env", "--scene", blend, "--json", out, "--lights", lights, "--window", "none")
    assert run.returncode == 0, run.stderr
    return out.read_text()


def test_world_plus_each_light_alone_adds_up_to_all(cli, lamp_blend, tmp_path):
    """Separate runs (each light alone, the world alone) add up to the run with all of them."""
    parts = [np.array(json.loads(_project(cli, lamp_blend, tmp_path, name))["coefficients"])
             for name in ("world", "Sun", "Lamp", "Panel")]
    everything = np.array(json.loads(_project(cli, lamp_blend, tmp_path, "all"))["coefficients"])
    np.testing.assert_allclose(sum(parts), everything, atol=ROUNDING)
    none = np.array(json.loads(_project(cli, lamp_blend, tmp_path, "none"))["coefficients"])
    assert not np.any(none)


def test_bad_lights_name_is_one_line_exit_2(cli, lamp_blend, tmp_path):
    out = tmp_path / "never.json"
    run = cli("project-env", "--scene", lamp_blend, "--json", out, "--lights", "Sun,Nope")
    assert run.returncode == 2
    errors = [line for line in run.stderr.splitlines() if line.startswith("shprt: error:")]
    assert len(errors) == 1 and "'Nope'" in errors[0]
    assert not out.exists()
    run = cli("bake", lamp_blend, "--objects", "ball", "--rays", "16", "--lights", "floor",
              "--report", tmp_path / "r.json")
    assert run.returncode == 2 and "'floor' is not a light object" in run.stderr
    assert not (tmp_path / "r.json").exists()


def test_a_light_named_twice_is_one_line_exit_2(cli, lamp_blend, tmp_path):
    """--lights Sun,Sun added the sun twice (twice its light, silently)."""
    out = tmp_path / "never.json"
    run = cli("project-env", "--scene", lamp_blend, "--json", out, "--lights", "Sun,Lamp,Sun")
    assert run.returncode == 2
    errors = [line for line in run.stderr.splitlines() if line.startswith("shprt: error:")]
    assert len(errors) == 1 and "'Sun' twice" in errors[0], run.stderr
    assert not out.exists()
    run = cli("bake", lamp_blend, "--objects", "ball", "--rays", "16", "--lights", "Lamp,Lamp",
              "--report", tmp_path / "r.json")
    assert run.returncode == 2 and "'Lamp' twice" in run.stderr, run.stderr
    assert not (tmp_path / "r.json").exists()


def test_bake_report_light_is_the_world_plus_its_light_sources(cli, lamp_blend, tmp_path):
    report, saved = tmp_path / "report.json", tmp_path / "baked.blend"
    run = cli("bake", lamp_blend, "--objects", "ball", "--rays", "16", "--report", report, "--save", saved,
              "--window", "none")
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    sources = data["light_sources"]
    assert [s["name"] for s in sources] == ["Lamp", "Panel", "Sun"]
    world = json.loads(_project(cli, lamp_blend, tmp_path, "world"))["coefficients"]
    total = np.array(world) + sum(np.array(s["coefficients"]) for s in sources)
    np.testing.assert_allclose(data["light"], total, atol=ROUNDING)
    # the ball's centre is 0.5 above the origin; the lamp 3.5 above it and off by (1, 1)
    lamp = next(s for s in sources if s["name"] == "Lamp")
    assert 5.0 < lamp["angle_from_distant"] < 30.0
    assert "warning" in lamp
    # and the saved scene holds the same parts
    check = ("import bpy, json; from shprt_addon.blender.ui import registration; registration.register(); "
             f"bpy.ops.wm.open_mainfile(filepath={str(saved)!r}); s = bpy.context.scene.shprt; "
             "print('SOURCES', json.dumps([[x.name, x.light_type, x.enabled, x.bands] for x in s.light_sources]))")
    import subprocess
    import sys
    from conftest import REPO
    printed = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=120,
                             cwd=REPO).stdout
    line = next(line for line in printed.splitlines() if line.startswith("SOURCES "))
    assert json.loads(line[len("SOURCES "):]) == [["Lamp", "POINT", True, 3], ["Panel", "AREA", True, 3],
                                                           ["Sun", "SUN", True, 3]]


def test_gltf_carries_the_total_and_each_source_in_its_frame(cli, lamp_blend, tmp_path):
    """scenes[0].extras: shprt_light the total, shprt_light_sources the parts (all enabled, factor 1),
    both turned into glTF's frame (Y up) by the same SH rotation as the total."""
    from gltf_files import Glb
    from shprt_addon.core.sh.rotation import sh_rotation_matrix
    glb_path = tmp_path / "lamps.glb"
    run = cli("bake", lamp_blend, "--objects", "ball", "--rays", "16", "--gltf", glb_path,
              "--report", tmp_path / "r.json")
    assert run.returncode == 0, run.stderr
    glb = Glb(glb_path)
    extras = glb.json["scenes"][0]["extras"]
    sources = extras["shprt_light_sources"]
    assert [(s["name"], s["type"], s["enabled"], s["factor"]) for s in sources] == \
        [("Lamp", "POINT", True, 1.0), ("Panel", "AREA", True, 1.0), ("Sun", "SUN", True, 1.0)]
    report = json.loads((tmp_path / "r.json").read_text())
    to_gltf = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    total = sh_rotation_matrix(to_gltf, 3) @ np.array(report["light"])       # the world + the three
    np.testing.assert_allclose(glb.scene_light(), total, rtol=1e-5, atol=1e-6 * abs(total[0, 0]))
    for source, blender in zip(sources, report["light_sources"]):
        turned = sh_rotation_matrix(to_gltf, 3) @ np.array(blender["coefficients"])
        np.testing.assert_allclose(source["coefficients"], turned, rtol=1e-5, atol=1e-6 * abs(turned[0, 0]))


def test_project_lights_operator_stores_the_sources_and_the_panel_lists_them(scene):
    from test_panel_draw import RecordingLayout, StandInPanel
    from shprt_addon.blender.ui.light_source_list import SHPRT_UL_light_sources
    ball = uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0))
    add_light(scene, 'SUN', "Sun", energy=2.0)
    add_light(scene, 'POINT', "Near", location=(0, 0, 1.5), energy=100.0, shadow_soft_size=0.1)
    store_light(scene, np.full((9, 3), 0.1), "a world")
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    parts = stored_light_sources(scene)
    assert [(p["name"], p["type"]) for p in parts] == [("Near", "POINT"), ("Sun", "SUN")]
    expected = [project_light_source(light_source(scene.objects[name]), [0, 0, 0], 3) for name in ("Near", "Sun")]
    for part, coefficients in zip(parts, expected):
        np.testing.assert_allclose(part["coefficients"], coefficients, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(stored_light(scene), 0.1 + sum(expected), rtol=1e-6, atol=1e-6)
    near = scene.shprt.light_sources["Near"]
    assert near.angle_from_distant > 10.0            # 1.5 above a ball of radius 0.5
    layout = RecordingLayout()
    StandInPanel(layout).draw(bpy.context)
    assert "light_sources" in layout.props and "shprt.project_lights" in layout.operators
    assert any("Near" in label for label in layout.labels)      # the warning names it
    row = RecordingLayout()
    SHPRT_UL_light_sources.draw_item(None, bpy.context, row, scene.shprt, near, 0, scene.shprt,
                                     "light_sources_index")
    assert row.props == ["enabled", "factor"] and row.labels == ["Near"]
    del ball


def test_project_lights_operator_refuses_a_light_at_the_centre(scene):
    uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0))
    add_light(scene, 'POINT', "Inside", location=(0, 0, 0), shadow_soft_size=0.0)
    bpy.context.view_layer.update()
    with pytest.raises(RuntimeError, match="light 'Inside': a point light of radius 0 at the centre"):
        bpy.ops.shprt.project_lights()
    assert len(scene.shprt.light_sources) == 0


def test_project_lights_names_the_lights_it_left_out_and_a_light_of_strength_0(scene, capfd):
    """A user's light that does not render (disabled in renders, in an excluded collection) or has strength 0:
    Project Lights says which and why (it said only "projected 1 light(s)"); what it stores is unchanged."""
    uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0))
    add_light(scene, 'SUN', "Dark", energy=0.0)
    add_light(scene, 'SUN', "Off").hide_render = True
    excluded = bpy.data.collections.new("excluded")
    scene.collection.children.link(excluded)
    lamp = add_light(scene, 'POINT', "Stored away", location=(0, 0, 3))
    scene.collection.objects.unlink(lamp)
    excluded.objects.link(lamp)
    bpy.context.view_layer.layer_collection.children["excluded"].exclude = True
    capfd.readouterr()
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    said = capfd.readouterr().out
    assert [p["name"] for p in stored_light_sources(scene)] == ["Dark"]
    assert "light 'Dark' adds nothing to the stored light (its strength or colour is 0" in said, said
    assert ("2 light(s) left out because they do not render: 'Off' (disabled in renders); 'Stored away' "
            "(not in view layer 'ViewLayer' (its collection is excluded))") in said, said


def test_a_moved_light_is_projected_again_alone(scene):
    """Moving, turning or changing a stored light re-projects that light from the stored centre;
    the other sources and the world stay as they were, the total is their sum."""
    from shprt_addon.blender.preview.live_lights import refresh_light_sources
    uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0))
    sun = add_light(scene, 'SUN', "Sun", energy=2.0)
    lamp = add_light(scene, 'POINT', "Lamp", location=(0, 0, 5), energy=100.0, shadow_soft_size=0.1)
    store_light(scene, np.full((9, 3), 0.1), "a world")
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    sun_before = stored_light_sources(scene)[1]["coefficients"]
    lamp.location = (3, 0, 4)
    lamp.data.energy = 50.0
    bpy.context.view_layer.update()          # the depsgraph handler (live light) sees the move
    assert refresh_light_sources(scene, {"Lamp"}) == ["Lamp"]      # (and calling it again is the same)
    fresh = project_light_source(light_source(lamp), [0, 0, 0], 3)
    parts = {p["name"]: p["coefficients"] for p in stored_light_sources(scene)}
    np.testing.assert_allclose(parts["Lamp"], fresh, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(parts["Sun"], sun_before, atol=0)
    np.testing.assert_allclose(stored_light(scene), 0.1 + parts["Lamp"] + parts["Sun"], rtol=1e-6, atol=1e-6)
    assert refresh_light_sources(scene, {"not stored", sun.name}) == ["Sun"]


def test_the_depsgraph_handler_reprojects_a_moved_light(scene):
    from shprt_addon.blender.preview.live import on_depsgraph_update
    uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0))
    lamp = add_light(scene, 'POINT', "Lamp", location=(0, 0, 5), energy=100.0)
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    before = stored_light(scene).copy()
    lamp.location = (0, 3, 4)
    bpy.context.view_layer.update()
    if on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        pytest.skip("the live handler is not registered in this session")
    fresh = project_light_source(light_source(lamp), [0, 0, 0], 3)
    np.testing.assert_allclose(stored_light(scene), fresh, rtol=1e-6, atol=1e-8)
    assert not np.allclose(before, fresh)


# --------------------------------------------------------------------------- instanced lights

def _lamp_collection(name="Lamps"):
    """A collection (not in the scene) holding a spot light 1 m above its origin, turned."""
    lamps = bpy.data.collections.new(name)
    data = bpy.data.lights.new("Lamp", 'SPOT')
    data.energy, data.shadow_soft_size, data.spot_size = 300.0, 0.2, math.radians(70)
    lamp = bpy.data.objects.new("Lamp", data)
    lamp.location, lamp.rotation_euler = (0.0, 0.0, 1.0), (0.3, 0.0, 0.0)
    lamps.objects.link(lamp)
    return lamps, lamp


def test_a_collection_instance_of_a_lamp_is_the_lamp_moved_there(scene):
    """An empty instancing a collection with a lamp gives the same coefficients as the lamp itself
    moved to the instance's world transform, named "Empty/Lamp"."""
    from mathutils import Matrix
    lamps, lamp = _lamp_collection()
    empty = bpy.data.objects.new("Empty", None)
    empty.instance_type, empty.instance_collection = 'COLLECTION', lamps
    empty.location, empty.rotation_euler, empty.scale = (1.0, -2.0, 3.0), (0.2, -0.4, 0.9), (1.0, 1.0, 1.0)
    scene.collection.objects.link(empty)
    bpy.context.view_layer.update()
    (instanced,) = scene_lights(scene)
    assert instanced.name == "Empty/Lamp"
    # the lamp itself, moved where the instance is (and in the scene): the same light
    lamp_there = bpy.data.objects.new("Lamp there", lamp.data)
    lamp_there.matrix_world = empty.matrix_world @ Matrix(lamp.matrix_world)
    scene.collection.objects.link(lamp_there)
    bpy.context.view_layer.update()
    centre = np.array([0.5, 0.5, 0.0])
    np.testing.assert_allclose(instanced.matrix, matrix_of(lamp_there), atol=1e-6)
    np.testing.assert_allclose(project_light_source(instanced, centre, 3),
                               project_light_source(light_source(lamp_there), centre, 3), rtol=1e-5, atol=1e-9)
    named = scene_lights(scene, LightSelection.parse("Empty/Lamp"))
    assert [s.name for s in named] == ["Empty/Lamp"]
    empty.hide_render = True                               # an instancer that does not render
    bpy.context.view_layer.update()
    assert [s.name for s in scene_lights(scene)] == ["Lamp there"]


def _stored_instance(scene, location=(1.0, -2.0, 3.0)):
    """A ball at the origin, an empty instancing the lamp collection at ``location``, the lights
    projected and stored (Project Lights): (empty, lamp)."""
    uv_sphere(scene, "ball", radius=0.5, location=(0, 0, 0))
    lamps, lamp = _lamp_collection()
    empty = bpy.data.objects.new("Empty", None)
    empty.instance_type, empty.instance_collection = 'COLLECTION', lamps
    empty.location = location
    scene.collection.objects.link(empty)
    bpy.context.view_layer.update()
    assert bpy.ops.shprt.project_lights() == {'FINISHED'}
    assert [p["name"] for p in stored_light_sources(scene)] == ["Empty/Lamp"]
    return empty, lamp


def _instance_now(scene):
    """The stored instanced lamp's fresh projection, from the stored centre, where it is instanced now."""
    (instanced,) = scene_lights(scene)
    return project_light_source(instanced, scene.shprt.light_sources["Empty/Lamp"].centre, 3)


def test_a_moved_instancer_projects_its_light_again(scene):
    """Moving the instancer moves the instanced lamp: refreshed by its stored name, the source is
    the lamp at the instance's new matrix, and the total follows."""
    from shprt_addon.blender.preview.live_lights import refresh_light_sources
    empty, _ = _stored_instance(scene)
    before = stored_light_sources(scene)[0]["coefficients"].copy()
    empty.location, empty.rotation_euler = (-1.0, 2.0, 2.5), (0.0, 0.4, 0.0)
    bpy.context.view_layer.update()
    assert refresh_light_sources(scene, {"Empty/Lamp"}) == ["Empty/Lamp"]
    after = stored_light_sources(scene)[0]["coefficients"]
    np.testing.assert_allclose(after, _instance_now(scene), rtol=1e-6, atol=1e-9)
    assert not np.allclose(after, before)
    np.testing.assert_allclose(stored_light(scene), after, rtol=1e-6, atol=1e-9)
    # an instancer that no longer instances the lamp keeps the last projection
    empty.instance_type = 'NONE'
    bpy.context.view_layer.update()
    assert refresh_light_sources(scene, {"Empty/Lamp"}) == []
    np.testing.assert_allclose(stored_light_sources(scene)[0]["coefficients"], after, atol=0)


def test_the_depsgraph_handler_follows_an_instancer_and_the_instanced_lamp(scene):
    """With Live Light on, moving the instancer, moving the lamp inside its collection, or changing the
    lamp's power each re-project the instanced source; moving an unrelated object does not."""
    from shprt_addon.blender.preview.live import on_depsgraph_update
    if on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        pytest.skip("the live handler is not registered in this session")
    empty, lamp = _stored_instance(scene, location=(0.0, 0.0, 2.0))      # the spot above the ball, lighting it
    assert scene.shprt.live_light
    other = bpy.data.objects.new("Other", None)
    scene.collection.objects.link(other)
    bpy.context.view_layer.update()
    stored = stored_light_sources(scene)[0]["coefficients"].copy()
    other.location = (5.0, 5.0, 5.0)                     # not an instancer of the lamp
    bpy.context.view_layer.update()
    np.testing.assert_allclose(stored_light_sources(scene)[0]["coefficients"], stored, atol=0)
    assert np.abs(stored).max() > 0
    for change in (lambda: setattr(empty, "location", (0.3, 0.2, 2.5)),
                   lambda: setattr(lamp, "location", (0.2, 0.0, 1.5)),
                   lambda: setattr(lamp.data, "energy", 120.0)):
        change()
        bpy.context.view_layer.update()
        now = stored_light_sources(scene)[0]["coefficients"]
        np.testing.assert_allclose(now, _instance_now(scene), rtol=1e-6, atol=1e-9)
        assert not np.allclose(now, stored)
        stored = now.copy()


def test_two_instances_of_one_lamp_have_unique_names(scene):
    """Two empties instancing one collection: "A/Lamp" and "B/Lamp", each at its own place."""
    lamps, _ = _lamp_collection()
    for name, x in (("A", 0.0), ("B", 4.0)):
        empty = bpy.data.objects.new(name, None)
        empty.instance_type, empty.instance_collection = 'COLLECTION', lamps
        empty.location = (x, 0.0, 0.0)
        scene.collection.objects.link(empty)
    bpy.context.view_layer.update()
    lights = scene_lights(scene)
    assert [s.name for s in lights] == ["A/Lamp", "B/Lamp"]
    np.testing.assert_allclose(lights[1].position - lights[0].position, [4.0, 0.0, 0.0], atol=1e-6)


# --------------------------------------------------------------------------- glTF import of the sources

@pytest.fixture(scope="module")
def lamps_glb(lamp_blend, tmp_path_factory):
    from bake_scenes import run_cli
    folder = tmp_path_factory.mktemp("lamps_glb")
    run = run_cli("bake", lamp_blend, "--objects", "ball", "--rays", "16", "--window", "none",
              "--gltf", folder / "lamps.glb", "--report", folder / "report.json")
    assert run.returncode == 0, run.stderr
    return folder / "lamps.glb", json.loads((folder / "report.json").read_text())


def test_gltf_import_restores_the_sources_and_exports_them_again_unchanged(scene, gltf_hooks, lamps_glb, tmp_path):
    """Import: scenes[0].extras.shprt_light_sources become scene.shprt.light_sources (Blender frame, the
    file's toggles and factors), the world's part the total minus them; exported again unchanged, the
    extras are the file's, byte for byte (as JSON values)."""
    from gltf_files import Glb, export_gltf
    glb_path, report = lamps_glb
    original = Glb(glb_path)
    assert bpy.ops.import_scene.gltf(filepath=str(glb_path)) == {'FINISHED'}
    parts = stored_light_sources(scene)
    assert [(p["name"], p["type"], p["enabled"], p["factor"]) for p in parts] == \
        [("Lamp", "POINT", True, 1.0), ("Panel", "AREA", True, 1.0), ("Sun", "SUN", True, 1.0)]
    for part, baked in zip(parts, report["light_sources"]):
        np.testing.assert_allclose(part["coefficients"], baked["coefficients"], rtol=1e-5,
                                   atol=1e-6 * abs(baked["coefficients"][0][0]))
    world = np.array(report["light"]) - sum(np.array(s["coefficients"]) for s in report["light_sources"])
    np.testing.assert_allclose(stored_world_light(scene), world, atol=1e-5 * abs(np.array(report["light"])).max())
    export_gltf(tmp_path / "again.glb")
    again = Glb(tmp_path / "again.glb").json["scenes"][0]["extras"]
    first = original.json["scenes"][0]["extras"]
    assert json.dumps(again["shprt_light_sources"]) == json.dumps(first["shprt_light_sources"])
    assert json.dumps(again["shprt_light"]) == json.dumps(first["shprt_light"])
    # a changed factor is the scene's own again: the file's numbers are no longer written (the
    # export itself would now leave the stale ball out, and with it the light: the list it would write)
    from shprt_addon.blender.export.gltf_export import BLENDER_TO_GLTF
    from shprt_addon.blender.export.gltf_light_sources import gltf_light_sources
    scene.shprt.light_sources["Lamp"].factor = 2.0
    changed = gltf_light_sources(scene, BLENDER_TO_GLTF)
    assert [s["factor"] for s in changed] == [2.0, 1.0, 1.0]
    for written, file_source in zip(changed, first["shprt_light_sources"]):
        np.testing.assert_allclose(written["coefficients"], file_source["coefficients"], rtol=1e-5,
                                   atol=1e-6 * abs(np.array(file_source["coefficients"])).max())


# --------------------------------------------------------------------------- project-env --preview

#: The picture is 8-bit sRGB: one step at the horizon's byte (about 60) is 1.7% of its linear
#: value, and the ratio below has that error twice at most.
PICTURE_RATIO_TOLERANCE = 0.05


def test_project_env_preview_shows_the_world_and_the_lights(tmp_path):
    """The left panel is the radiance seen from the centre: the world (constant 0.05) plus a disk
    light of power 100 W, 8 m across, 4 m straight above (half-angle 45 degrees): radiance
    P / (pi A) above, the world alone at the horizon. A delta sun is named in a note."""
    from bake_scenes import reset_blender, run_cli
    from viewer_browser import read_png
    from shprt_addon.core.colour import srgb_to_linear
    scene = reset_blender()
    uv_sphere(scene, "ball", radius=0.1, location=(0, 0, 0))
    constant_world(scene, (0.05, 0.05, 0.05))
    add_light(scene, 'AREA', "Disk", location=(0, 0, 4), energy=100.0, shape='DISK', size=8.0)
    add_light(scene, 'SUN', "Sun", rotation=(0.5, 0.2, 0), energy=2.0, angle=0.0)
    blend = save_blend(tmp_path / "disk.blend")
    ratios = {}
    for lights in ("all", "world"):
        png = tmp_path / f"{lights}.png"
        run = run_cli("project-env", "--scene", blend, "--lights", lights, "--preview", png)
        assert run.returncode == 0, run.stderr
        left = srgb_to_linear(read_png(png)[..., :3].astype(np.float64) / 255.0)[:, :512]
        top, horizon = left[int(0.1 * 256)].mean(), left[128].mean()
        ratios[lights] = top / horizon
        assert ("light 'Sun' is smaller than a pixel" in run.stderr) == (lights == "all")
    # Without --preview there is no panel to leave the sun out of: no note about one (there was).
    run = run_cli("project-env", "--scene", blend, "--json", tmp_path / "light.json")
    assert run.returncode == 0 and "smaller than a pixel" not in run.stderr, run.stderr
    disk = 100.0 / (math.pi * math.pi / 4 * 8.0 ** 2)
    assert ratios["all"] == pytest.approx((0.05 + disk) / 0.05, rel=PICTURE_RATIO_TOLERANCE)
    assert ratios["world"] == pytest.approx(1.0, rel=PICTURE_RATIO_TOLERANCE)


def test_geometry_node_instances_of_a_lamp_are_lights_at_their_points(scene):
    """Instance on Points of a lamp (Object Info, As Instance) on a mesh's two vertices: two lights
    at the points (in the carrier's world frame), "Carrier/Lamp" and "Carrier/Lamp 2"."""
    _, lamp = _lamp_collection()
    lamp.location, lamp.rotation_euler = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    points = bpy.data.meshes.new("points")
    points.from_pydata([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0)], [], [])
    carrier = bpy.data.objects.new("Carrier", points)
    carrier.location = (0.0, 1.0, 2.0)
    scene.collection.objects.link(carrier)
    tree = bpy.data.node_groups.new("instances", 'GeometryNodeTree')
    tree.interface.new_socket("Geometry", in_out='INPUT', socket_type='NodeSocketGeometry')
    tree.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
    given, out = tree.nodes.new('NodeGroupInput'), tree.nodes.new('NodeGroupOutput')
    info = tree.nodes.new('GeometryNodeObjectInfo')
    info.inputs["Object"].default_value = lamp
    info.inputs["As Instance"].default_value = True
    place = tree.nodes.new('GeometryNodeInstanceOnPoints')
    tree.links.new(given.outputs[0], place.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], place.inputs["Instance"])
    tree.links.new(place.outputs["Instances"], out.inputs[0])
    carrier.modifiers.new("instances", 'NODES').node_group = tree
    bpy.context.view_layer.update()
    lights = scene_lights(scene)
    assert [s.name for s in lights] == ["Carrier/Lamp", "Carrier/Lamp 2"]
    np.testing.assert_allclose(sorted(s.position.tolist() for s in lights), [[0, 1, 2], [3, 1, 2]], atol=1e-6)

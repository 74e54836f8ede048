"""The bake's surface accuracy options through the command line: --surface-error (and --fit)."""

import bpy
import pytest

from bake_scenes import cube, grid, mesh_object, read_json, run_cli, save_blend
from world_scenes import constant_world

pytestmark = pytest.mark.blender

RAYS = 32
SURFACE_POINTS = 300
REFERENCE_RAYS = 256
#: Two 256-ray references at the same 300 points differ by about this much AO RMS (the notes' 4096-ray figure,
#: 0.0007, scaled by sqrt(16)): below it a change in the surface error is the reference's noise.
REFERENCE_NOISE_AO = 0.003


def _cube_on_plane(path):
    grid(bpy.context.scene, "ground", segments=2, size=4.0)       # 9 vertices: coarse under the cube
    cube(bpy.context.scene, "box", size=1.0, location=(0, 0, 0.5))
    constant_world(bpy.context.scene, (1.0, 1.0, 1.0))
    return save_blend(path)


def test_surface_error_is_reported_per_object_and_off_by_default(scene, tmp_path):
    """--surface-error N adds {points, reference_rays, ao_rms, irradiance_rms_percent} per object; the
    coarse ground under a cube has a contact shadow its 9 vertices miss, so its AO error is clearly > 0;
    without the flag there is no such key and the bake's rays do not count the reference's."""
    blend = _cube_on_plane(tmp_path / "scene.blend")
    with_error, without = tmp_path / "with.json", tmp_path / "without.json"
    result = run_cli("bake", blend, "--rays", RAYS, "--report", with_error, "--surface-error", SURFACE_POINTS,
                     "--surface-error-rays", REFERENCE_RAYS)
    assert result.returncode == 0, result
    assert run_cli("bake", blend, "--rays", RAYS, "--report", without).returncode == 0
    report, plain = read_json(with_error), read_json(without)
    assert report["rays"] == plain["rays"]
    by_name = {o["name"]: o["surface_error"] for o in report["objects"]}
    for entry in by_name.values():
        assert set(entry) == {"points", "reference_rays", "ao_rms", "irradiance_rms_percent"}
        assert 0 < entry["points"] <= SURFACE_POINTS and entry["reference_rays"] == REFERENCE_RAYS
        assert entry["irradiance_rms_percent"] is not None        # the world lights the report
    assert by_name["ground"]["ao_rms"] > 0.05
    assert all("surface_error" not in o for o in plain["objects"])


@pytest.mark.parametrize("target", [[], ["--target", "texels", "--resolution", "8"]], ids=["vertices", "texels"])
def test_an_object_without_area_gets_a_note_instead_of_a_surface_error(scene, tmp_path, target):
    """A quad whose corners lie on one line has no surface to place points on: the others are measured,
    it gets no surface_error and a note naming it (it crashed the bake before)."""
    blend_scene = bpy.context.scene
    grid(blend_scene, "ground", segments=2, size=4.0).data.uv_layers.new(name="UVMap")
    line = mesh_object(blend_scene, "line", [(0, 0, 1), (1, 0, 1), (2, 0, 1), (3, 0, 1)], [(0, 1, 2, 3)])
    line.data.uv_layers.new(name="UVMap")
    constant_world(blend_scene, (1.0, 1.0, 1.0))
    blend = save_blend(tmp_path / "line.blend")
    result = run_cli("bake", blend, "--rays", 8, *target, "--surface-error", 20, "--surface-error-rays", 8,
                     "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    report = read_json(tmp_path / "r.json")
    by_name = {o["name"]: o for o in report["objects"]}
    assert "surface_error" in by_name["ground"] and "surface_error" not in by_name["line"]
    assert any("'line'" in n and "no surface error measured" in n for n in report["notes"]), report["notes"]


@pytest.mark.parametrize("flags", [("--surface-error", 0), ("--surface-error", 10, "--surface-error-rays", 0)])
def test_bad_surface_error_settings_exit_2_with_one_line(scene, tmp_path, flags):
    blend = _cube_on_plane(tmp_path / "scene.blend")
    result = run_cli("bake", blend, "--report", tmp_path / "r.json", *flags)
    assert result.returncode == 2 and len(result.errors) == 1 and "--surface-error" in result.errors[0], result
    assert not (tmp_path / "r.json").exists()


def test_least_squares_fit_adds_its_samples_rays_reports_its_choice_and_lowers_the_coarse_grounds_error(
        scene, tmp_path):
    """--fit least-squares: the point bake plus each object's surface samples (the report's rays are the point
    bake's plus fit_samples x fit_rays_per_sample); each object says what the held-out choice took; the coarse
    ground's contact shadow, missed by its 9 vertices, is seen by the samples, so the fit is chosen there and its
    surface error falls. The convex box gains nothing from a fit (its faces see open sky and the contact hides
    under it): whatever it got, its error must not rise beyond the reference's noise. The saved mesh holds the
    fitted values (finite) in the usual attributes."""
    blend = _cube_on_plane(tmp_path / "scene.blend")
    reports = {}
    for fit in ("point", "least-squares"):
        path = tmp_path / f"{fit}.json"
        result = run_cli("bake", blend, "--rays", 128, "--fit", fit, "--report", path, "--save",
                         tmp_path / f"{fit}.blend", "--surface-error", SURFACE_POINTS,
                         "--surface-error-rays", REFERENCE_RAYS)
        assert result.returncode == 0, result
        reports[fit] = read_json(path)
    point, fitted = reports["point"], reports["least-squares"]
    assert point["fit"] == "point" and fitted["fit"] == "least-squares"
    by_name = {o["name"]: o for o in fitted["objects"]}
    extra = sum(o["fit_samples"] * o["fit_rays_per_sample"] for o in by_name.values())
    assert fitted["rays"] == point["rays"] + extra and all(o["fit_rays_per_sample"] == 16 for o in by_name.values())
    ground = by_name["ground"]
    assert ground["fit_choice"] == "least-squares" and ground["fit_samples"] == 512 and ground["fit_pull"] > 0
    assert set(ground["fit_held_out"]) >= {"point"} and ground["fit_held_out"]["point"] == 1.0
    errors = {fit: {o["name"]: o["surface_error"]["ao_rms"] for o in r["objects"]} for fit, r in reports.items()}
    assert errors["least-squares"]["ground"] < errors["point"]["ground"], errors
    assert errors["least-squares"]["box"] <= errors["point"]["box"] + REFERENCE_NOISE_AO, errors
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "least-squares.blend"), load_ui=False)
    from bake_scenes import transfer_of
    import numpy as np
    values = transfer_of(bpy.data.objects["ground"].data)
    assert np.all(np.isfinite(values)) and values.shape[1] == 9


def test_unknown_fit_is_refused_with_one_line(scene, tmp_path):
    blend = _cube_on_plane(tmp_path / "scene.blend")
    result = run_cli("bake", blend, "--report", tmp_path / "r.json", "--fit", "cubic")
    assert result.returncode == 2 and len(result.errors) == 1 and "--fit" in result.errors[0], result


def test_denoise_is_reported_and_refused_with_least_squares(scene, tmp_path):
    """--denoise: the report and the metadata say so, and the saved values are finite and differ from the
    plain bake's; with --fit least-squares it is refused with one line before any work."""
    blend = _cube_on_plane(tmp_path / "scene.blend")
    plain, filtered = tmp_path / "plain.blend", tmp_path / "filtered.blend"
    assert run_cli("bake", blend, "--rays", RAYS, "--save", plain).returncode == 0
    result = run_cli("bake", blend, "--rays", RAYS, "--denoise", "--report", tmp_path / "r.json", "--save", filtered)
    assert result.returncode == 0, result
    assert read_json(tmp_path / "r.json")["denoise"] is True
    import numpy as np
    from bake_scenes import transfer_of
    bpy.ops.wm.open_mainfile(filepath=str(plain), load_ui=False)
    before = transfer_of(bpy.data.objects["ground"].data).copy()
    bpy.ops.wm.open_mainfile(filepath=str(filtered), load_ui=False)
    mesh = bpy.data.objects["ground"].data
    after = transfer_of(mesh)
    assert np.all(np.isfinite(after)) and not np.array_equal(before, after)
    assert mesh["shprt"]["denoise"] == 1
    refused = run_cli("bake", blend, "--denoise", "--fit", "least-squares", "--report", tmp_path / "x.json")
    assert refused.returncode == 2 and len(refused.errors) == 1 and "--denoise" in refused.errors[0], refused
    assert not (tmp_path / "x.json").exists()


def test_target_error_chooses_per_object_and_says_why(scene, tmp_path):
    """--target-error with two objects that differ: an open plane far from everything (its transfer is exact
    whatever the rays) gets the fewest rays; a plane under a roof (noise) gets more. Each object's report
    says what it got and the pilot's figures; each mesh's metadata holds its own rays."""
    from shprt_addon.core.bake.auto_preset import RAY_LADDER
    grid(bpy.context.scene, "open", segments=4, size=2.0, location=(50, 0, 0))
    grid(bpy.context.scene, "shaded", segments=8, size=2.0)
    grid(bpy.context.scene, "roof", segments=1, size=1.2, location=(0, 0, 0.3))
    constant_world(bpy.context.scene, (1.0, 1.0, 1.0))
    blend = save_blend(tmp_path / "two.blend")
    report_path, out = tmp_path / "r.json", tmp_path / "out.blend"
    result = run_cli("bake", blend, "--objects", "open,shaded", "--target-error", 1.0, "--report", report_path,
                     "--save", out)
    assert result.returncode == 0, result
    report = read_json(report_path)
    by_name = {o["name"]: o for o in report["objects"]}
    assert by_name["open"]["preset"]["rays"] == RAY_LADDER[0]
    assert by_name["shaded"]["preset"]["rays"] > RAY_LADDER[0]
    for entry in by_name.values():
        assert {"bands", "rays", "method", "noise_percent_at_pilot", "truncation_percent"} <= set(entry["preset"])
        assert entry["preset"]["reached"] is True
    assert not any("out of reach" in n for n in report["notes"])
    assert report["rays"] == sum(o["sample_points"] * o["preset"]["rays"] for o in report["objects"])
    # A target no ray count of the presets meets: the most rays, reached false, and a note naming the object.
    short = run_cli("bake", blend, "--objects", "shaded", "--target-error", 0.001, "--report", tmp_path / "s.json")
    assert short.returncode == 0, short
    unreached = read_json(tmp_path / "s.json")
    assert unreached["objects"][0]["preset"]["rays"] == RAY_LADDER[-1]
    assert unreached["objects"][0]["preset"]["reached"] is False
    assert any("out of reach" in n and "'shaded'" in n and "noise" in n for n in unreached["notes"]), unreached["notes"]
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    for name in ("open", "shaded"):
        assert bpy.data.objects[name].data["shprt"]["rays"] == by_name[name]["preset"]["rays"]


def _ball_floor_and_box(path):
    """A ball above a floor beside a box, a constant world and a sun: least squares at 64 rays fits the ball (its
    held-out choice) and gives one of its vertices a negative T_0 (AO about -0.005)."""
    from bake_scenes import uv_sphere
    grid(bpy.context.scene, "floor", segments=8, size=4.0)
    uv_sphere(bpy.context.scene, "ball", segments=12, rings=6, radius=0.5, location=(0, 0, 0.6))
    cube(bpy.context.scene, "box", size=0.5, location=(1.2, 0, 0.25))
    constant_world(bpy.context.scene, (0.3, 0.4, 0.6))
    from light_scenes import add_light
    add_light(bpy.context.scene, 'SUN', "Sun", rotation=(0.4, 0.3, 0.0), energy=3.0, angle=0.2)
    return save_blend(path)


def test_least_squares_keeps_the_auto_window_of_the_other_vertices(scene, tmp_path):
    """A vertex no window can shade non-negatively (T_0 < 0) shrank the automatic window of the whole
    bake to width 1, the light's DC term only; it is left out of the window's search."""
    blend = _ball_floor_and_box(tmp_path / "scene.blend")
    widths = {}
    for fit in ("point", "least-squares"):
        run = run_cli("bake", blend, "--rays", "64", "--fit", fit, "--report", tmp_path / f"{fit}.json")
        assert run.returncode == 0, run.stderr
        widths[fit] = read_json(tmp_path / f"{fit}.json")["window_width"]
    assert widths["least-squares"] > 2.0 and widths["point"] > 2.0, widths


@pytest.mark.parametrize("flags", [["--target-error", "5"], ["--method", "auto", "--objective", "shading"]],
                         ids=["target-error", "objective shading"])
@pytest.mark.parametrize("lights", [[], ["--lights", "none"]], ids=["black world", "no lights"])
def test_what_is_measured_under_the_light_is_refused_when_the_light_is_black(scene, tmp_path, flags, lights):
    """A world of strength 0 (or --lights none) is a light of nine zeros: every shaded error under it is 0,
    whatever the bake, so --target-error and the shading objective are refused in one line naming the flag;
    nothing is written. The same bake with the coefficient objective runs."""
    grid(bpy.context.scene, "ground", segments=2, size=4.0)
    cube(bpy.context.scene, "box", size=1.0, location=(0, 0, 0.5))
    constant_world(bpy.context.scene, (1.0, 1.0, 1.0), strength=0.0)
    blend = save_blend(tmp_path / "black.blend")
    result = run_cli("bake", blend, "--rays", 8, *flags, *lights, "--report", tmp_path / "r.json")
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert flags[0 if flags[0] == "--target-error" else 2] in result.errors[0] and "black" in result.errors[0]
    assert not (tmp_path / "r.json").exists()
    plain = run_cli("bake", blend, "--rays", 8, "--method", "auto", *lights, "--report", tmp_path / "p.json")
    assert plain.returncode == 0, plain

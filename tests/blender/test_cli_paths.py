"""Every path a user takes through the command line says what it does (issue 13, "The command line").

Each case runs ``python -m shprt_addon`` as a subprocess, as a user would: outputs are
checked before any work and written all or none; a bake that keeps nothing is refused;
render-preview validates its size and writes exactly the file it names; progress goes to
stderr (one line per stage, a live line on a terminal, nothing with --quiet); --window and
--mode; --scene NAME; and no "module changed on disk" line.

Tests run as root, for whom a read-only folder is writable: unwritable targets are made
with a path under a regular file (FILE/x.blend) or under /proc, where nothing can be made.
"""

import json
import os
import pty
import select
import subprocess
import sys
import time

import bpy
import numpy as np
import pytest

from bake_scenes import REPO, assert_one_error_line, cube, grid, run_cli, save_blend, small_scene_blend
from script_runner import SCRIPTS
from world_scenes import constant_world, environment_world, equirect_cap, float_image

from shprt_addon.blender.scene.attributes import METADATA_KEY, read_transfer
from shprt_addon.blender.scene.light_store import stored_light
from shprt_addon.core.codec.metrics import negative_irradiance_share
from shprt_addon.core.sh.convolution import apply_window

pytestmark = pytest.mark.blender

RAYS = 8


@pytest.fixture
def small_blend(scene, tmp_path):
    """A 5 x 5 grid and a cube above it, in a constant world, seen by a camera: a bake of milliseconds."""
    return small_scene_blend(scene, tmp_path / "small.blend")


@pytest.fixture
def sunny_blend(scene, tmp_path):
    """A cube on a grid under a small, bright sun and a dim sky: its unwindowed 3-band light rings
    below zero in the cube's shadow."""
    grid(scene, "ground", segments=16, size=4.0)
    cube(scene, "box", size=1.0, location=(0, 0, 0.5))
    pixels = equirect_cap(128, 64, (0.6, 0.2, 0.77), 4.0, 400.0) + 0.05
    rgba = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,))], axis=2).astype(np.float32)
    environment_world(scene, float_image("sun", rgba))
    return save_blend(tmp_path / "sunny.blend")


def assert_refused_before_work(result, *names):
    """Exit 2, one 'shprt: error:' line naming ``names``, and no stage had begun (no progress line)."""
    assert_one_error_line(result, *names, before_work=True)


def stray_files(folder):
    return sorted(name for name in os.listdir(folder) if name.startswith(".") or name.endswith(".partial"))


# --------------------------------------------------------------------------- 1. outputs before the first ray

@pytest.mark.parametrize("flag, name", [("--save", "x.blend"), ("--report", "x.json"), ("--gltf", "x.glb")])
def test_bake_output_under_a_file_is_refused_before_the_bake(small_blend, tmp_path, flag, name):
    """An output whose folder is a regular file is one error naming the flag and the path, before the blend
    is even read (no progress line), and nothing is written."""
    (tmp_path / "a_file").write_text("")
    target = tmp_path / "a_file" / name
    result = run_cli("bake", small_blend, "--rays", RAYS, flag, target)
    assert_refused_before_work(result, flag, target)
    assert stray_files(tmp_path) == []


def test_bake_output_where_no_folder_can_be_made_is_refused(small_blend):
    """--save /proc/no/such/dir/x.blend (issue 13's FileNotFoundError traceback) is one clean error."""
    target = "/proc/no/such/dir/x.blend"
    assert_refused_before_work(run_cli("bake", small_blend, "--rays", RAYS, "--save", target), "--save", target)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a chmod'ed folder anyway")
def test_bake_output_in_a_read_only_folder_is_refused(small_blend, tmp_path):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        result = run_cli("bake", small_blend, "--rays", RAYS, "--report", folder / "r.json")
        assert_refused_before_work(result, "--report", folder)
    finally:
        folder.chmod(0o755)


@pytest.mark.parametrize("command, flag", [("bake", "--report"), ("project-env", "--json"),
                                           ("project-env", "--preview"), ("render-preview", "--out")])
def test_a_folder_given_as_the_output_file_is_refused_without_a_partial(small_blend, tmp_path, command, flag):
    """A folder named as an output file is refused (issue 13: --report DIR left a stray .partial file)."""
    folder = tmp_path / ("taken.png" if flag == "--out" else "taken")
    folder.mkdir()
    args = {"bake": ["bake", small_blend, "--rays", RAYS],
            "project-env": ["project-env", "--scene", small_blend],
            "render-preview": ["render-preview", small_blend]}[command]
    result = run_cli(*args, flag, folder)
    assert_refused_before_work(result, flag, folder, "is a folder")
    assert stray_files(tmp_path) == [] and os.listdir(folder) == []


@pytest.mark.parametrize("command", ["project-env --json", "project-env --preview", "render-preview --out"])
def test_other_commands_check_their_outputs_first(small_blend, tmp_path, command):
    (tmp_path / "a_file").write_text("")
    name, flag = command.split()
    target = tmp_path / "a_file" / ("x.png" if flag != "--json" else "x.json")
    source = ["--scene", small_blend] if name == "project-env" else [small_blend]
    assert_refused_before_work(run_cli(name, *source, flag, target), flag, target)


def test_one_bad_output_means_no_output_at_all(small_blend, tmp_path):
    """--save ok.blend --gltf BAD/x.glb writes nothing (issue 13: it wrote ok.blend, then failed)."""
    (tmp_path / "a_file").write_text("")
    ok, bad = tmp_path / "ok.blend", tmp_path / "a_file" / "x.glb"
    result = run_cli("bake", small_blend, "--rays", RAYS, "--save", ok, "--report", tmp_path / "r.json", "--gltf", bad)
    assert_refused_before_work(result, "--gltf", bad)
    assert not ok.exists() and not (tmp_path / "r.json").exists() and stray_files(tmp_path) == []


def test_a_missing_folder_is_made_and_every_output_written_and_named(small_blend, tmp_path):
    """A folder that can be made is made (as before); every output lands under exactly its name, each is
    named on stdout, and no staging folder is left."""
    out = tmp_path / "new" / "deeper"
    result = run_cli("bake", small_blend, "--rays", RAYS, "--save", out / "b.blend", "--gltf", out / "b.gltf",
                     "--report", out / "r.json")
    assert result.returncode == 0, result
    assert sorted(os.listdir(out)) == ["b.bin", "b.blend", "b.gltf", "r.json"]
    for name in ("b.blend", "b.gltf", "r.json"):
        assert f"shprt: wrote {out / name}" in result.stdout
    assert json.load(open(out / "b.gltf"))["buffers"][0]["uri"] == "b.bin"


def test_two_flags_naming_one_file_are_refused(small_blend, tmp_path):
    same = tmp_path / "same.json"
    assert_refused_before_work(run_cli("bake", small_blend, "--save", same, "--report", same),
                               "--save", "--report", same)


def test_gltf_extension_is_checked(small_blend, tmp_path):
    """--gltf x.obj would be written as a .gltf under another name: refused instead."""
    assert_refused_before_work(run_cli("bake", small_blend, "--gltf", tmp_path / "x.obj"), "--gltf", ".glb")


def test_gltf_whose_bin_would_land_on_a_folder_is_refused_before_work(small_blend, tmp_path):
    """A .gltf writes its buffer as NAME.bin beside it: a folder of that name is refused before any work,
    naming the buffer (it was found only after the bake, naming the staging path); apply-job checks the
    same, and its --gltf's extension too."""
    (tmp_path / "scene.bin").mkdir()
    assert_refused_before_work(run_cli("bake", small_blend, "--rays", RAYS, "--gltf", tmp_path / "scene.gltf"),
                               "--gltf", str(tmp_path / "scene.bin"), "is a folder")
    job = tmp_path / "job.npz"
    assert run_cli("bake", small_blend, "--rays", RAYS, "--export-job", job).returncode == 0
    part = tmp_path / "part.npz"
    assert run_cli("trace", job, "--chunk", "1/1", "--out", part).returncode == 0
    for target in (tmp_path / "scene.gltf", tmp_path / "scene.obj"):
        refused = run_cli("apply-job", small_blend, job, part, "--gltf", target)
        assert_refused_before_work(refused, "--gltf")


def test_exporter_failure_prints_no_traceback(tmp_path):
    """When the glTF exporter itself fails (a file name the system refuses), its traceback, which it prints
    on the process's stderr before raising, is held back: the failure is one CommandError line and stderr
    has no traceback (issue 13: 13 lines of exporter traceback)."""
    command = [sys.executable, os.path.join(SCRIPTS, "export_failure.py"), str(tmp_path)]
    done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=120)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stderr[-3000:]
    message = json.loads(lines[-1][len("RESULT "):])["message"]
    assert message and "\n" not in message and "File name too long" in message, message
    assert "Traceback" not in done.stderr and "Traceback" not in done.stdout, done.stderr[-3000:]


# --------------------------------------------------------------------------- 2. a bake must keep something

def test_bake_without_outputs_is_refused(small_blend):
    """bake FILE.blend alone would bake and throw the result away (issue 13): refused, naming the flags."""
    result = run_cli("bake", small_blend)
    assert_refused_before_work(result, "--save", "--gltf", "--report")


# --------------------------------------------------------------------------- 3. render-preview's size and file

@pytest.fixture
def baked_blend(small_blend, tmp_path):
    out = tmp_path / "baked.blend"
    result = run_cli("bake", small_blend, "--rays", RAYS, "--method", "M2", "--save", out)
    assert result.returncode == 0, result
    return out


@pytest.mark.parametrize("width", [0, -5])
def test_render_preview_refuses_a_width_below_one(baked_blend, tmp_path, width):
    out = tmp_path / "p.png"
    assert_refused_before_work(run_cli("render-preview", baked_blend, "--out", out, "--width", width), "--width")
    assert not out.exists()


def test_render_preview_writes_a_jpeg_under_its_own_name(baked_blend, tmp_path):
    """--out p.jpg writes a JPEG at p.jpg (issue 13: it wrote p.png and named p.jpg) and says so."""
    out = tmp_path / "p.jpg"
    result = run_cli("render-preview", baked_blend, "--out", out, "--width", 32, "--samples", 1)
    assert result.returncode == 0, result
    assert out.read_bytes()[:3] == b"\xff\xd8\xff"
    assert sorted(os.listdir(tmp_path)) == ["baked.blend", "p.jpg", "small.blend"]
    assert str(out) in result.stdout


def test_render_preview_refuses_an_unknown_extension(baked_blend, tmp_path):
    assert_refused_before_work(run_cli("render-preview", baked_blend, "--out", tmp_path / "p.tiff"), ".png", ".jpg")


@pytest.mark.parametrize("mode", ["decoded", "difference"])
def test_render_preview_modes(baked_blend, tmp_path, mode):
    """--mode decoded|difference render a quantized bake (the preview material's modes)."""
    out = tmp_path / f"{mode}.png"
    result = run_cli("render-preview", baked_blend, "--out", out, "--width", 16, "--samples", 1, "--mode", mode)
    assert result.returncode == 0, result
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_render_preview_mode_decoded_needs_a_quantized_bake(small_blend, tmp_path):
    float_bake = tmp_path / "float.blend"
    assert run_cli("bake", small_blend, "--rays", RAYS, "--save", float_bake).returncode == 0
    result = run_cli("render-preview", float_bake, "--out", tmp_path / "p.png", "--mode", "decoded")
    assert result.returncode == 2 and len(result.errors) == 1 and "quantized" in result.errors[0], result


# --------------------------------------------------------------------------- 4. progress

STAGES = ["reading", "building the ray scene", "tracing", "compressing", "writing the attributes", "writing --report"]


def test_progress_is_one_line_per_stage_off_a_terminal(small_blend, tmp_path):
    """With stderr a pipe, each stage prints one 'shprt: progress:' line, in order; no carriage returns."""
    result = run_cli("bake", small_blend, "--rays", RAYS, "--method", "M2", "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    found = [next((i for i, line in enumerate(result.progress) if stage in line), None) for stage in STAGES]
    assert None not in found and found == sorted(found), result.progress
    assert "\r" not in result.stderr


def test_quiet_prints_no_progress(small_blend, tmp_path):
    result = run_cli("bake", small_blend, "--rays", RAYS, "--quiet", "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    assert result.progress == [] and "\r" not in result.stderr


def test_quiet_keeps_stdout_to_shprts_own_lines(small_blend, tmp_path):
    """Blender's own stdout lines (Read blend, Info: Saved copy as, the glTF exporter's INFO, Cycles'
    render lines) are kept out with --quiet; shprt's summary and wrote lines stay, the same as without."""
    outputs = ("--save", tmp_path / "baked.blend", "--gltf", tmp_path / "baked.glb", "--report", tmp_path / "r.json")
    loud = run_cli("bake", small_blend, "--rays", RAYS, *outputs)
    quiet = run_cli("bake", small_blend, "--rays", RAYS, "--quiet", *outputs)
    assert loud.returncode == 0 and quiet.returncode == 0, (loud, quiet)
    own = [line for line in loud.stdout.splitlines() if line.startswith("shprt:")]
    assert len(own) < len(loud.stdout.splitlines()), loud.stdout        # Blender did print its own lines
    assert all(line.startswith("shprt:") for line in quiet.stdout.splitlines()), quiet.stdout
    assert [line for line in quiet.stdout.splitlines() if not line.startswith("shprt: baked")] == \
        [line for line in own if not line.startswith("shprt: baked")]
    assert sum(line.startswith("shprt: wrote") for line in quiet.stdout.splitlines()) == 3
    rendered = run_cli("render-preview", tmp_path / "baked.blend", "--out", tmp_path / "p.png", "--width", 32,
                       "--samples", 1, "--quiet")
    assert rendered.returncode == 0, rendered
    lines = rendered.stdout.splitlines()
    assert lines and all(line.startswith("shprt:") for line in lines), rendered.stdout


def test_progress_on_a_terminal_is_a_live_line(small_blend, tmp_path):
    """With stderr a terminal (a pty), tracing rewrites one line: carriage returns, percent, rays/s, time left."""
    main, secondary = pty.openpty()
    process = subprocess.Popen([sys.executable, "-m", "shprt_addon", "bake", small_blend, "--rays", "64",
                                "--report", str(tmp_path / "r.json")], cwd=REPO, stdout=subprocess.DEVNULL,
                               stderr=secondary)
    os.close(secondary)
    chunks, deadline = [], time.monotonic() + 120
    while time.monotonic() < deadline:
        ready, _, _ = select.select([main], [], [], 1.0)
        if ready:
            try:
                data = os.read(main, 4096)
            except OSError:              # the pty closes when the process ends
                break
            if not data:
                break
            chunks.append(data)
        elif process.poll() is not None:
            break
    os.close(main)
    assert process.wait(timeout=60) == 0
    text = b"".join(chunks).decode("utf-8", "replace")
    assert "\rshprt: progress: tracing" in text and "100.0%" in text, text
    assert "M rays/s" in text and " left" in text, text


# --------------------------------------------------------------------------- 5. --window

def _light_and_transfer(path):
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    scene = bpy.context.scene
    meshes = [o.data for o in scene.objects if o.type == 'MESH']
    return stored_light(scene), np.concatenate([read_transfer(m, 3) for m in meshes]), meshes


def test_bake_window_is_applied_stored_and_reported(addon, sunny_blend, tmp_path):
    """--window hanning: the report's light is the unwindowed projection times the Hanning factors, the
    stored light is that light, and report and mesh metadata name the window."""
    none_report, hanning_report = tmp_path / "none.json", tmp_path / "hanning.json"
    out = tmp_path / "hanning.blend"
    assert run_cli("bake", sunny_blend, "--rays", RAYS, "--window", "none", "--report", none_report).returncode == 0
    assert run_cli("bake", sunny_blend, "--rays", RAYS, "--window", "hanning", "--report", hanning_report,
                   "--save", out).returncode == 0
    none, hanning = json.load(open(none_report)), json.load(open(hanning_report))
    assert none["window"] == "none" and hanning["window"] == "hanning"
    np.testing.assert_allclose(hanning["light"], apply_window(none["light"], "hanning"), rtol=1e-12)
    assert hanning["light_unwindowed"] == none["light"] == none["light_unwindowed"]
    light, _, meshes = _light_and_transfer(out)
    np.testing.assert_allclose(light, hanning["light"], rtol=1e-6)
    assert all(m[METADATA_KEY]["window"] == "hanning" for m in meshes)


def test_auto_window_keeps_every_baked_vertex_non_negative(addon, sunny_blend, tmp_path):
    """Under a small sun the unwindowed light shades some shadowed vertex negative (so this can fail); with
    --window auto no baked vertex is negative in any channel, and the width is reported."""
    results = {}
    for window in ("none", "auto"):
        out, report = tmp_path / f"{window}.blend", tmp_path / f"{window}.json"
        assert run_cli("bake", sunny_blend, "--rays", 64, "--window", window, "--save", out,
                       "--report", report).returncode == 0
        light, transfer, meshes = _light_and_transfer(out)
        results[window] = (negative_irradiance_share(transfer, light), json.load(open(report)), meshes)
    assert results["none"][0] > 0
    share, report, meshes = results["auto"]
    assert share == 0.0 and report["window"] == "auto" and report["window_width"] > 0
    assert all(m[METADATA_KEY]["window_width"] == pytest.approx(report["window_width"]) for m in meshes)
    # A width at or below bands - 1 sets the top band(s) to 0, and a note says so (it changes the light a lot).
    assert report["window_width"] > 2                   # (4.09 here: every band kept, so no note)
    assert not [n for n in report["notes"] if n.startswith("window auto:")], report["notes"]


def test_an_auto_window_that_drops_a_band_says_so(scene):
    """A delta light at the horizon (the SH of one direction: deep negative lobes) over a box on a ground:
    keeping every shadowed vertex nonnegative takes a Hanning width at or below 2 (1.92 measured), which
    sets band 2 of the light to 0;
    the bake's notes say so, with band 1's factor, and point to --window none."""
    from bake_scenes import bake
    from shprt_addon.core.sh.basis import sh_basis
    ground = grid(scene, "ground", segments=8, size=4.0)
    box = cube(scene, "box", size=1.0, location=(0, 0, 0.5))
    towards = np.array([[1.0, 0.0, 0.0]])
    light = np.repeat(sh_basis(towards, 3).T, 3, axis=1) * 10.0
    result = bake([ground, box], rays=64, light=light, window="auto")
    notes = [n for n in result.notes if n.startswith("window auto:")]
    assert len(notes) == 1, result.notes
    assert "band(s) 2 of the light to 0" in notes[0] and "--window none" in notes[0]
    factor = float(notes[0].split("band 1 x ")[1].split(")")[0])
    assert 0.0 < factor < 1.0


def test_render_preview_window(baked_blend, tmp_path):
    out = tmp_path / "w.png"
    result = run_cli("render-preview", baked_blend, "--out", out, "--width", 16, "--samples", 1, "--window", "auto")
    assert result.returncode == 0 and out.exists(), result


# --------------------------------------------------------------------------- 6. --scene NAME

@pytest.fixture
def two_scene_blend(scene, tmp_path):
    """'First' holds CubeInFirst under a grey world; 'Second' holds CubeInSecond under a brighter one."""
    scene.name = "First"
    cube(scene, "CubeInFirst")
    constant_world(scene, (0.2, 0.2, 0.2))
    second = bpy.data.scenes.new("Second")
    cube(second, "CubeInSecond")
    constant_world(second, (0.8, 0.8, 0.8))
    bpy.context.window.scene = scene
    return save_blend(tmp_path / "two.blend")


def test_bake_scene_by_name(two_scene_blend, tmp_path):
    """--scene Second bakes that scene's objects (issue 13: "object 'CubeInSecond' is not in scene 'First'")."""
    report = tmp_path / "r.json"
    result = run_cli("bake", two_scene_blend, "--scene", "Second", "--objects", "CubeInSecond", "--rays", RAYS,
                     "--report", report)
    assert result.returncode == 0, result
    assert [o["name"] for o in json.load(open(report))["objects"]] == ["CubeInSecond"]


@pytest.mark.parametrize("command", ["bake", "render-preview"])
def test_a_missing_scene_is_named(two_scene_blend, tmp_path, command):
    extra = ["--report", tmp_path / "r.json"] if command == "bake" else ["--out", tmp_path / "p.png"]
    result = run_cli(command, two_scene_blend, "--scene", "Third", *extra)
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert "'Third'" in result.errors[0] and "'First'" in result.errors[0] and "'Second'" in result.errors[0]


def test_project_env_scene_name(two_scene_blend, tmp_path):
    """project-env --scene FILE --scene-name Second projects Second's world: L00 = 2 sqrt(pi) x 0.8."""
    out = tmp_path / "light.json"
    result = run_cli("project-env", "--scene", two_scene_blend, "--scene-name", "Second", "--json", out)
    assert result.returncode == 0, result
    assert json.load(open(out))["coefficients"][0][0] == pytest.approx(2 * np.sqrt(np.pi) * 0.8, rel=1e-5)


# --------------------------------------------------------------------------- 7. no reload line

def test_no_module_reload_line(small_blend, tmp_path):
    """addon_utils.enable reloaded the package on every run ("module changed on disk ... reloading...")."""
    result = run_cli("bake", small_blend, "--rays", RAYS, "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    assert "changed on disk" not in result.stdout + result.stderr
    assert "reloading" not in result.stdout + result.stderr


def test_a_saved_blend_keeps_its_relative_image_paths(tmp_path):
    """--save into another folder: the saved file's relative image paths still find the images.
    (The .blend is staged beside its target: Blender rewrites relative paths for the folder a file
    is saved in, and a file staged one folder deeper pointed one folder too far up, so the demo's
    render lost its world image.)"""
    import shutil
    source = tmp_path / "scenes"          # beside the output folder, as sample_scenes/ is beside out/
    source.mkdir()
    for name in ("shprt_sample.blend", "courtyard.exr"):
        shutil.copy(os.path.join(REPO, "sample_scenes", name), source / name)
    out = tmp_path / "out" / "baked.blend"
    result = run_cli("bake", source / "shprt_sample.blend", "--rays", "1",
                     "--objects", "Pillar", "--save", out, "--quiet")
    assert result.returncode == 0, result
    check = ("import bpy, json, os; bpy.ops.wm.open_mainfile(filepath=%r); "
             "print('RESULT', json.dumps([(i.filepath, os.path.exists(bpy.path.abspath(i.filepath))) "
             "for i in bpy.data.images if i.source == 'FILE']))" % str(out))
    done = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=120)
    images = json.loads([line for line in done.stdout.splitlines() if line.startswith("RESULT ")][-1][7:])
    assert images, "the sample scene's world image is a file"
    assert all(found for _, found in images), images
    assert sorted(os.listdir(out.parent)) == ["baked.blend"], "no staging file is left beside it"

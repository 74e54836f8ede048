"""Bounces with the other bake options: --fit least-squares, --denoise and --target-error.

What each does with bounces (docs/NOTES-bounces.md, "With the other bake options"):
- least-squares: the direct transfer is fitted as without bounces, the gathered bounces are
  added on top (total_c = fitted + gathered total_c - gathered direct);
- --denoise: the direct transfer and the RGB total are filtered with the direct's weights;
- --target-error: the pilot chooses bands, rays and methods on the direct light; bounces stay
  as given, and every object is traced at the largest ray count chosen (the gather traces the
  whole ray scene at one count).
Known answers: with albedo 0 the RGB total is the option's direct transfer bit for bit, and that
direct transfer is the bounce-free bake's bit for bit; --target-error with bounces equals the
plain bake with the bands and rays it chose, bit for bit.
"""

import json

import bpy
import numpy as np
import pytest

from bake_scenes import bake, grid, transfer_of, uv_sphere
from bounce_scenes import diffuse_material
from shprt_addon.blender.scene.attributes import read_rgb_transfer
from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.core.bake.fit_bake import FitSettings

pytestmark = pytest.mark.blender

RAYS = 32
#: The bounce part (total - direct) of two bakes compared through float32 attributes: each value
#: rounded once on the way in (|value| < 4 here, float32's spacing there 2.4e-7), twice in a difference.
FLOAT32_ROUNDING = 1e-6

OPTIONS = {"least-squares": {"fit": FitSettings("least-squares")}, "denoise": {"denoise": True}}


def _ball_on_red_plane(scene):
    plane = grid(scene, "plane", segments=6, size=4.0)
    plane.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    ball = uv_sphere(scene, "ball", segments=16, rings=8, radius=0.5, location=(0, 0, 0.55))
    bpy.context.view_layer.update()
    return ball, plane


def _rgb_and_direct(obj):
    return read_rgb_transfer(obj.data, 3), transfer_of(obj.data).astype(np.float64)


@pytest.mark.parametrize("option", list(OPTIONS))
def test_zero_albedo_gives_the_options_own_direct_transfer(scene, option):
    """Albedo 0: every channel of the RGB total is SHPRT_T*, bit for bit, and SHPRT_T* is the bounce-free bake
    with the same option, bit for bit (a fit or a filter of the total that differed from the direct's fails)."""
    ball, plane = _ball_on_red_plane(scene)
    bake([ball, plane], rays=RAYS, **OPTIONS[option])
    alone = {o.name: transfer_of(o.data).copy() for o in (ball, plane)}
    result = bake([ball, plane], rays=RAYS, bounces=BounceSettings(1), albedo=(0.0, 0.0, 0.0), **OPTIONS[option])
    assert result.bounces_done == 1
    for obj in (ball, plane):
        rgb, direct = _rgb_and_direct(obj)
        assert np.array_equal(transfer_of(obj.data), alone[obj.name]), obj.name
        for c in range(3):
            assert np.array_equal(rgb[:, :, c], direct), (obj.name, c)
    assert ball.data["shprt"]["fit"] == ("least-squares" if option == "least-squares" else "point")
    assert bool(ball.data["shprt"]["denoise"]) == (option == "denoise")


def test_least_squares_keeps_the_gathered_bounces(scene):
    """With the red plane: the least-squares bake's bounce part equals the point bake's (to float32 rounding),
    its direct part is the bounce-free least-squares bake's bit for bit, and its rays add the fit's own samples
    (the gather's direct part is the point bake the fit starts from: not traced twice). The fit is forced
    (held_out=False): the held-out choice would keep this smooth ball's traced values, and the test is about
    the fitted direct part."""
    ball, plane = _ball_on_red_plane(scene)
    forced = FitSettings("least-squares", held_out=False)
    fitted_alone = bake([ball], rays=RAYS, fit=forced)
    fitted_direct = transfer_of(ball.data).copy()
    point = bake([ball], rays=RAYS, bounces=BounceSettings(2))
    rgb, point_direct = _rgb_and_direct(ball)
    point_bounce = rgb - point_direct[:, :, None]
    assert point_bounce[:, 0, 0].mean() > 3 * point_bounce[:, 0, 1].mean() > 0      # red from below
    fitted = bake([ball], rays=RAYS, bounces=BounceSettings(2), fit=forced)
    rgb, direct = _rgb_and_direct(ball)
    assert np.array_equal(transfer_of(ball.data), fitted_direct)
    assert not np.array_equal(direct, point_direct)                  # the fit ran
    np.testing.assert_allclose(rgb - direct[:, :, None], point_bounce, rtol=0, atol=FLOAT32_ROUNDING)
    samples = fitted_alone.objects[0].fit
    assert fitted.rays == point.rays + samples["fit_samples"] * samples["fit_rays_per_sample"]
    assert ball.data["shprt"]["fit"] == "least-squares"


def test_denoise_filters_the_rgb_total_with_the_directs_weights(scene):
    """--denoise with bounces: the direct part is the bounce-free denoised bake's bit for bit, and the RGB
    total is the gathered total filtered with the direct's weights (the filter run once on the direct and
    the total side by side), bit for bit; the filter changes it (it is filtered, not copied)."""
    from shprt_addon.blender.bake.bake_job import BakeJob
    from shprt_addon.core.bake.denoise import denoise_mesh_transfer
    from shprt_addon.core.bake.transfer import TransferSettings
    ball, plane = _ball_on_red_plane(scene)
    bake([ball], rays=RAYS, denoise=True)
    denoised_direct = transfer_of(ball.data).copy()
    settings = TransferSettings(bands=3, rays=RAYS)
    job = BakeJob([ball], bpy.context.evaluated_depsgraph_get(), settings, denoise=True,
                  bounces=BounceSettings(1))
    try:
        job.run()
        target = job.targets[0]
        gathered = job.bounce_result
        count = target.samples.positions.shape[0]
        both = denoise_mesh_transfer(np.hstack([gathered.direct[:count], gathered.total[:count].reshape(count, -1)]),
                                     target.arrays, target.samples, RAYS)
        expected = both[:, 9:].reshape(count, 9, 3)[target.samples.element_to_point]
        assert np.array_equal(job.rgb[0], expected)
        assert not np.array_equal(job.rgb[0], gathered.total[:count][target.samples.element_to_point])
        job.finish()
    except BaseException:
        job.discard()
        raise
    assert np.array_equal(transfer_of(ball.data), denoised_direct)


@pytest.fixture
def saved_pair(scene, tmp_path):
    _ball_on_red_plane(scene)
    world = bpy.data.worlds.new("grey")
    world.color = (0.5, 0.5, 0.5)
    scene.world = world
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def _saved_rgb(path):
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return {name: read_rgb_transfer(bpy.data.objects[name].data, int(bpy.data.objects[name].data["shprt"]["bands"]))
            for name in ("ball", "plane")}


def test_cli_target_error_with_bounces_equals_the_bake_it_chose(saved_pair, tmp_path, cli):
    """--target-error 5 --bounces 1: one ray count for both objects, the bounces done, and the RGB transfer
    equal, bit for bit, to a plain --bounces 1 bake with the bands and rays it chose."""
    report = tmp_path / "target.json"
    run = cli("bake", saved_pair, "--target-error", "5", "--bounces", "1", "--report", report,
              "--save", tmp_path / "target.blend")
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    assert data["bounces_done"] == 1
    rays = {o["name"]: o["preset"]["rays"] for o in data["objects"]}
    assert len(set(rays.values())) == 1, rays
    plain = cli("bake", saved_pair, "--bounces", "1", "--bands", data["bands"], "--rays", rays["ball"],
                "--save", tmp_path / "plain.blend")
    assert plain.returncode == 0, plain.stderr
    chosen, again = _saved_rgb(tmp_path / "target.blend"), _saved_rgb(tmp_path / "plain.blend")
    for name in chosen:
        assert np.array_equal(chosen[name], again[name]), name


def test_cli_least_squares_and_denoise_take_bounces(saved_pair, tmp_path, cli):
    """--bounces with --fit least-squares or --denoise bakes through the command line and says so."""
    for flags in (["--fit", "least-squares"], ["--denoise"]):
        report = tmp_path / "r.json"
        run = cli("bake", saved_pair, "--rays", RAYS, "--bounces", "1", *flags, "--report", report)
        assert run.returncode == 0, run.stderr
        data = json.loads(report.read_text())
        assert data["bounces_done"] == 1 and data["fit"] == ("least-squares" if "--fit" in flags else "point")
        assert data["denoise"] == ("--denoise" in flags)


def test_cli_target_error_takes_an_rgb_codec_without_a_method(saved_pair, tmp_path, cli):
    """--target-error picks the methods, so --rgb-codec needs no --method beside it (it was refused:
    'got --method float', the default the pilot does not use)."""
    out = tmp_path / "target.blend"
    run = cli("bake", saved_pair, "--target-error", "5", "--bounces", "1", "--rgb-codec", "3x32", "--save", out)
    assert run.returncode == 0, run.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    codecs = {name: bpy.data.objects[name].data["shprt"].get("rgb_codec") for name in ("ball", "plane")}
    packed = {name: c["rgb_codec"] for name, c in codecs.items() if c is not None}
    assert packed and set(packed.values()) == {"3x32"}, codecs


def test_cli_target_error_keeps_the_rgb_codec_given(saved_pair, tmp_path, cli):
    """--target-error chooses each object's direct codes; --rgb-codec 3x32 stays the RGB codec of every
    object it packs (it fell back to the default 3x48 once)."""
    out = tmp_path / "target.blend"
    run = cli("bake", saved_pair, "--target-error", "5", "--bounces", "1", "--rgb-codec", "3x32",
              "--method", "M2", "--save", out)
    assert run.returncode == 0, run.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    codecs = {name: bpy.data.objects[name].data["shprt"].get("rgb_codec") for name in ("ball", "plane")}
    packed = {name: c for name, c in codecs.items() if c is not None}
    assert packed, f"the pilot packed no object, so the test shows nothing: {codecs}"
    for name, codec in packed.items():
        assert codec["rgb_codec"] == "3x32", (name, codec.to_dict())


def test_cli_target_error_reports_the_quantizer_and_rgb_codec_the_pilot_packed_with(saved_pair, tmp_path, cli):
    """The report's top level named the flags' settings: with --target-error (the default --method float,
    which the pilot does not use) 'quantizer' and 'rgb_codec' were null beside objects the pilot packed
    (their own 'rgb_codec' 3x48) and a top-level 'method' M-something. Now they name what packed them."""
    report = tmp_path / "target.json"
    run = cli("bake", saved_pair, "--target-error", "5", "--bounces", "1", "--report", report)
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    packed = {o["name"]: o["rgb_codec"] for o in data["objects"] if o.get("rgb_codec")}
    assert packed, f"the pilot packed no object, so the test shows nothing: {data['objects']}"
    assert data["rgb_codec"] == "3x48" and set(packed.values()) == {"3x48"}, (data["rgb_codec"], packed)
    if any(o["preset"]["method"].startswith("M") for o in data["objects"]):
        assert data["quantizer"] == "midrise", data["quantizer"]


def test_cli_target_error_keeps_the_quantizer_given(saved_pair, tmp_path, cli):
    """--target-error chooses each object's method; --quantizer midtread stays the quantizer of the M1-M4
    codes it packs (the pilot measured, and the bake packed, with midrise whatever --quantizer said)."""
    out, report = tmp_path / "target.blend", tmp_path / "target.json"
    run = cli("bake", saved_pair, "--target-error", "5", "--bounces", "1", "--quantizer", "midtread",
              "--save", out, "--report", report)
    assert run.returncode == 0, run.stderr
    bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
    codecs = {name: bpy.data.objects[name].data["shprt"].get("codec") for name in ("ball", "plane")}
    uniform = {name: c["quantizers"][0] for name, c in codecs.items() if c is not None and c["method"][0] == "M"}
    assert uniform, f"the pilot packed no object with M1-M4, so the test shows nothing: {codecs}"
    assert set(uniform.values()) == {"midtread"}, uniform
    assert json.loads(report.read_text())["quantizer"] == "midtread"

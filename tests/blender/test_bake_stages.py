"""The bake's per-stage timing (the report's ``stages``, docs/INTERFACE.md): every stage named, each
non-negative, together no more than the bake's ``seconds``."""

import bpy
import pytest

from bake_scenes import bake, cube, grid, read_json, run_cli, save_blend, uv_sphere
from shprt_addon.blender.bake.stage_clock import STAGES

pytestmark = pytest.mark.blender

#: The stages are disjoint intervals inside the one interval ``seconds`` measures, each
#: read with time.perf_counter, so their sum can exceed it only by the rounding of a
#: handful of float additions of numbers below a minute.
SUM_SLACK_SECONDS = 1e-9


def _check_stages(stages, seconds):
    assert list(stages) == list(STAGES)
    assert all(isinstance(v, float) and v >= 0.0 for v in stages.values()), stages
    assert sum(stages.values()) <= seconds + SUM_SLACK_SECONDS, (stages, seconds)


def test_stages_are_every_stage_and_add_up_to_no_more_than_the_bake(scene):
    """A quantized two-object bake: every stage key, non-negative, summed <= seconds; the ones that
    must take time here (reading a mesh, building Embree, tracing rays, writing attributes) do."""
    from shprt_addon.core.codec.compression import CompressionSettings
    ground = grid(scene, "ground", segments=8)
    ball = uv_sphere(scene, "ball", location=(0, 0, 0.6))
    result = bake([ground, ball], rays=64, compression=CompressionSettings("M3"))
    _check_stages(result.stages, result.seconds)
    for name in ("reading", "building", "tracing", "projecting", "quantizing", "writing"):
        assert result.stages[name] > 0.0, name


def _cli_bake(tmp_path):
    """A ground and a box saved and baked by the command a user runs: (its CliResult, the .blend, the report)."""
    grid(bpy.context.scene, "ground", segments=4)
    cube(bpy.context.scene, "box", size=0.5, location=(0, 0, 1))
    blend = save_blend(tmp_path / "stages.blend")
    report_path = tmp_path / "report.json"
    result = run_cli("bake", blend, "--rays", 16, "--report", report_path)
    assert result.returncode == 0, result
    return result, blend, read_json(report_path)


def test_cli_report_has_the_stages(scene, tmp_path):
    """bake --report writes ``stages`` with the same rule, through the command a user runs."""
    _, _, report = _cli_bake(tmp_path)
    _check_stages(report["stages"], report["seconds"])


def test_cli_progress_says_how_long_each_stage_took(scene, tmp_path):
    """The command line's progress ends the bake with one line of every stage's milliseconds (what the
    report's ``stages`` holds), so a log shows where the time went; --quiet prints no progress at all."""
    import re
    result, blend, report = _cli_bake(tmp_path)
    took = [line for line in result.progress if line.startswith("shprt: progress: took ")]
    assert len(took) == 1, result.progress
    pairs = re.findall(r"(\w+) (\d+) ms", took[0])
    assert [name for name, _ in pairs] == list(STAGES)
    stages = report["stages"]
    for name, ms in pairs:                 # the line rounds the report's seconds to milliseconds
        assert int(ms) == round(stages[name] * 1e3), (name, ms, stages[name])
    quiet = run_cli("bake", blend, "--rays", 16, "--quiet", "--report", tmp_path / "quiet.json")
    assert quiet.returncode == 0 and quiet.progress == [], quiet


@pytest.mark.parametrize("flags", [[], ["--method", "M2", "--bounces", "1"]], ids=["float", "M2 with bounces"])
def test_a_texel_bake_reports_its_stages_and_says_how_long_they_took(scene, tmp_path, flags):
    """--target texels: the report's ``stages`` by the same rule (it was null), the texels' rays counted
    as tracing, their codes as quantizing, the maps' writing as writing; the progress names the texels'
    tracing and ends with the one line of stage times; each object entry says its fit (point)."""
    from texel_scenes import uv_grid
    uv_grid(bpy.context.scene, "ground", segments=4, size=3.0)
    uv_grid(bpy.context.scene, "roof", segments=1, size=1.0, location=(0, 0, 0.5))
    blend = save_blend(tmp_path / "texels.blend")
    result = run_cli("bake", blend, "--objects", "ground", "--target", "texels", "--resolution", 32, "--rays", 16,
                     *flags, "--report", tmp_path / "r.json")
    assert result.returncode == 0, result
    report = read_json(tmp_path / "r.json")
    _check_stages(report["stages"], report["seconds"])
    for name in ("reading", "building", "tracing", "projecting", "writing"):
        assert report["stages"][name] > 0.0, name
    if flags:
        assert report["stages"]["quantizing"] > 0.0
    assert report["objects"][0]["fit"] == "point"
    assert any(line.startswith("shprt: progress: tracing the texels of 1 object(s)") for line in result.progress)
    assert sum(line.startswith("shprt: progress: took ") for line in result.progress) == 1, result.progress

"""A bake shipped as a job: export-job, trace over ranges in separate processes, apply-job, equals the
plain bake bit for bit; a part of another job, an overlap or a gap is refused by name and writes nothing.

The reference is ``bake`` itself on the sample scene (five objects, POINT and CORNER
domains) at a low ray count; every SHPRT_ attribute of every mesh must be the same
bytes. A different seed must differ (the comparison can fail).
"""

import random
import re

import bpy
import numpy as np
import pytest

from shprt_addon.core.job.job_file import read_job
from shprt_addon.core.job.parts import Part, write_part
from bake_scenes import run_cli
from job_helpers import RAYS, SAMPLE, baked_attributes

pytestmark = pytest.mark.blender

@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """(folder, the plain bake's attributes, the exported job's path)."""
    folder = tmp_path_factory.mktemp("jobs")
    result = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--save", folder / "plain.blend")
    assert result.returncode == 0, result
    result = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--export-job", folder / "job.npz")
    assert result.returncode == 0, result
    return folder, baked_attributes(folder / "plain.blend"), folder / "job.npz"


def _trace_and_apply(folder, job, pieces, tag):
    parts = []
    for k in range(1, pieces + 1):
        part = folder / f"{tag}_{k}of{pieces}.npz"
        result = run_cli("trace", job, "--chunk", f"{k}/{pieces}", "--out", part, "--workers", 1)
        assert result.returncode == 0, result
        parts.append(part)
    random.Random(pieces).shuffle(parts)
    out = folder / f"{tag}_applied.blend"
    result = run_cli("apply-job", SAMPLE, job, *parts, "--save", out)
    assert result.returncode == 0, result
    return baked_attributes(out)


def test_two_ranges_applied_equal_the_plain_bake(addon, plain):
    folder, expected, job = plain
    assert _trace_and_apply(folder, job, 2, "two") == expected


@pytest.mark.slow
@pytest.mark.parametrize("pieces", [1, 3, 7])
def test_one_three_and_seven_ranges_in_any_order_equal_the_plain_bake(addon, plain, pieces):
    folder, expected, job = plain
    assert _trace_and_apply(folder, job, pieces, f"n{pieces}") == expected


def test_the_job_holds_the_scene_and_another_seed_differs(addon, plain, tmp_path):
    folder, expected, job_path = plain
    job = read_job(str(job_path))
    assert [o["name"] for o in job.objects] == sorted(expected, key=[o["name"] for o in job.objects].index)
    assert {o["domain"] for o in job.objects} == {"POINT", "CORNER"}
    assert job.settings["transfer"]["rays"] == RAYS and job.light.shape == (9, 3)
    result = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 6, "--save", tmp_path / "other.blend")
    assert result.returncode == 0, result
    assert baked_attributes(tmp_path / "other.blend") != expected


def test_another_jobs_part_an_overlap_and_a_gap_are_refused_by_name(addon, plain, tmp_path):
    folder, _, job_path = plain
    job = read_job(str(job_path))
    n, width = job.point_count, job.settings["transfer"]["bands"] ** 2
    rows = np.zeros((n, width))
    write_part(str(tmp_path / "head.npz"), Part(job.content_hash, 0, n // 2, rows[:n // 2], "embree"))
    write_part(str(tmp_path / "tail.npz"), Part(job.content_hash, n // 2, n, rows[n // 2:], "embree"))
    write_part(str(tmp_path / "wide.npz"), Part(job.content_hash, n // 2 - 1, n, rows[n // 2 - 1:], "embree"))
    write_part(str(tmp_path / "foreign.npz"), Part("0" * 64, n // 2, n, rows[n // 2:], "embree"))
    (tmp_path / "cut.npz").write_bytes((tmp_path / "tail.npz").read_bytes()[:500])
    cases = {("head.npz", "foreign.npz"): "'foreign.npz' .*another job",
             ("head.npz", "wide.npz"): "'head.npz' .* and 'wide.npz' .* overlap",
             ("head.npz",): f"no part covers points {n // 2}:{n}",
             ("head.npz", "cut.npz"): "cut.npz' is damaged"}
    for parts, message in cases.items():
        out = tmp_path / "never.blend"
        result = run_cli("apply-job", SAMPLE, job_path, *[tmp_path / p for p in parts], "--save", out)
        assert result.returncode == 2 and len(result.errors) == 1, result
        assert re.search(message, result.errors[0]), result.errors[0]
        assert not out.exists()


def test_apply_job_refuses_a_blend_that_is_not_the_jobs(addon, plain, tmp_path):
    """The job's objects moved in the .blend: refused naming the object, nothing written."""
    folder, _, job_path = plain
    bpy.ops.wm.open_mainfile(filepath=SAMPLE, load_ui=False)
    name = read_job(str(job_path)).objects[0]["name"]
    bpy.data.objects[name].location.x += 0.25
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "moved.blend"), copy=True)
    parts = []
    for k in (1, 2):
        parts.append(folder / f"two_{k}of2.npz")
        if not parts[-1].exists():
            assert run_cli("trace", job_path, "--chunk", f"{k}/2", "--out", parts[-1]).returncode == 0
    result = run_cli("apply-job", tmp_path / "moved.blend", job_path, *parts, "--save", tmp_path / "out.blend")
    assert result.returncode == 2 and f"object '{name}'" in result.errors[0], result
    assert not (tmp_path / "out.blend").exists()


def test_export_job_refuses_outputs_it_does_not_write(plain, tmp_path):
    result = run_cli("bake", SAMPLE, "--export-job", tmp_path / "job.npz", "--save", tmp_path / "x.blend")
    assert result.returncode == 2 and "--save" in result.errors[0], result
    assert not (tmp_path / "job.npz").exists() and not (tmp_path / "x.blend").exists()


@pytest.mark.parametrize("flags, named", [(["--fit", "least-squares"], "--fit"), (["--surface-error", "10"], "--surface-error"),
                                          (["--target", "texels", "--uv", "UVMap"], "--target")])
def test_what_a_job_cannot_carry_is_refused(tmp_path, flags, named):
    result = run_cli("bake", SAMPLE, "--export-job", tmp_path / "job.npz", *flags)
    assert result.returncode == 2 and named in result.errors[0], result
    assert not (tmp_path / "job.npz").exists()

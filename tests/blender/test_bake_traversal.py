"""The traversal setting (raytrace/traversal.py) through every path a user takes: bake --traversal, the
report and the meshes' metadata, a job exported, traced and applied, the panel's Traversal and the
Bake operator, the texel bake and the bounce gather, the BVHTree fallback. The default stays
watertight (Embree's robust flag, as before); tests/core/test_traversal.py holds what each does in Embree.
"""

import bpy
import pytest

from bake_scenes import bake, cube, grid, read_json, run_cli, save_blend
from job_helpers import RAYS, SAMPLE, baked_attributes
from texel_scenes import texel_bake, uv_grid

from shprt_addon.blender.bake.bake_job import BakeJob, SLOW_BACKEND_WARNING
from shprt_addon.blender.bake.remote_bake import SceneReading
from shprt_addon.blender.bake.texel_bake import TexelBakeJob
from shprt_addon.blender.scene.bake_inputs import BakeInputError
from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.core.bake.transfer import TransferSettings
from shprt_addon.core.job.job_file import read_job
from shprt_addon.core.texels.texel_settings import TexelSettings
from shprt_addon.farm.trace_range import job_occluder
from shprt_addon.raytrace.traversal import TRAVERSALS

pytestmark = pytest.mark.blender


def _ground_and_box(scene):
    ground = grid(scene, "ground", segments=4)
    box = cube(scene, "box", size=0.5, location=(0, 0, 1))
    return [ground, box]


def test_bake_reports_and_records_the_traversal(scene, tmp_path):
    """The default report and metadata say watertight; --traversal fast says fast in both."""
    _ground_and_box(scene)
    blend = save_blend(tmp_path / "two.blend")
    for flags, expected in (([], "watertight"), (["--traversal", "fast"], "fast")):
        out, report = tmp_path / f"{expected}.blend", tmp_path / f"{expected}.json"
        result = run_cli("bake", blend, "--rays", 16, *flags, "--report", report, "--save", out)
        assert result.returncode == 0, result
        assert read_json(report)["traversal"] == expected and read_json(report)["backend"] == "embree"
        bpy.ops.wm.open_mainfile(filepath=str(out), load_ui=False)
        assert {o.data["shprt"]["traversal"] for o in bpy.data.objects} == {expected}


def test_an_unknown_traversal_is_one_line_naming_the_flag(tmp_path):
    result = run_cli("bake", SAMPLE, "--traversal", "bogus", "--save", tmp_path / "never.blend")
    assert result.returncode == 2 and len(result.errors) == 1 and "--traversal" in result.errors[0], result
    assert result.stderr.count("\n") == 1 and not (tmp_path / "never.blend").exists()


def test_bake_objects_refuses_an_unknown_traversal_before_reading(scene):
    objects = _ground_and_box(scene)
    with pytest.raises(BakeInputError, match="traversal must be one of watertight, fast, got 'robust'"):
        bake(objects, rays=8, traversal="robust")
    assert "shprt" not in objects[0].data


def test_a_fast_job_applied_equals_the_fast_bake(addon, tmp_path):
    """export-job --traversal fast carries it; the worker's Embree scene is the fast one; two ranges
    applied give the one-machine fast bake's attributes byte for byte, and the report says fast."""
    plain = tmp_path / "plain.blend"
    result = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--traversal", "fast", "--save", plain)
    assert result.returncode == 0, result
    job_path = tmp_path / "job.npz"
    result = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--traversal", "fast", "--export-job", job_path)
    assert result.returncode == 0, result
    job = read_job(str(job_path))
    assert job.settings["traversal"] == "fast" and job_occluder(job).traversal == "fast"
    parts = []
    for k in (1, 2):
        parts.append(tmp_path / f"part{k}.npz")
        result = run_cli("trace", job_path, "--chunk", f"{k}/2", "--out", parts[-1], "--workers", 1)
        assert result.returncode == 0, result
    applied, report = tmp_path / "applied.blend", tmp_path / "applied.json"
    result = run_cli("apply-job", SAMPLE, job_path, *parts, "--save", applied, "--report", report)
    assert result.returncode == 0, result
    assert read_json(report)["traversal"] == "fast"
    expected = baked_attributes(plain)
    assert baked_attributes(applied) == expected
    assert {o.data["shprt"]["traversal"] for o in bpy.data.objects if o.type == 'MESH'} == {"fast"}


def test_every_bake_path_builds_its_one_occluder_with_the_traversal(scene):
    """A vertex bake, a bounce gather (which traces through the same occluder), a texel bake, and the
    part of a job with bounces that runs where the rows come back (SceneReading, trace_here)."""
    objects = _ground_and_box(scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    settings = TransferSettings(rays=8)
    jobs = [BakeJob(objects, depsgraph, settings, traversal="fast"),
            BakeJob(objects, depsgraph, settings, bounces=BounceSettings(1), traversal="fast"),
            SceneReading(bounces=BounceSettings(1), traversal="fast").prepare(objects, depsgraph, settings, None, None,
                                                                             trace_here=True)]
    try:
        assert [job.occluder.inner.traversal for job in jobs] == ["fast"] * 3
        assert BakeJob(objects, depsgraph, settings).occluder.inner.traversal == "watertight"
    finally:
        for job in jobs:
            job.discard()
    ground = uv_grid(scene, "uv ground", segments=4, location=(0, 0, -0.5))
    texel_job = TexelBakeJob([ground], depsgraph, settings, TexelSettings(8, 8, None, 1, None), traversal="fast")
    texel_job.discard()
    assert texel_job.occluder.inner.traversal == "fast"
    texel_bake([ground], width=8, rays=8, traversal="fast")
    assert ground.data["shprt_texels"]["traversal"] == "fast"


def test_the_panel_offers_traversal_and_the_bake_operator_uses_it(scene):
    from test_panel_draw import draw
    assert [item.identifier for item in scene.shprt.bl_rna.properties["traversal"].enum_items] == \
        [name.upper() for name, _, _ in TRAVERSALS]
    assert [item.description for item in scene.shprt.bl_rna.properties["traversal"].enum_items] == \
        [description for _, _, description in TRAVERSALS]
    assert scene.shprt.traversal == 'WATERTIGHT'
    objects = _ground_and_box(scene)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]
    assert "traversal" in draw(bpy.context).props
    scene.shprt.rays, scene.shprt.traversal = 16, 'FAST'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert {o.data["shprt"]["traversal"] for o in objects} == {"fast"}
    assert any(text.endswith(", fast traversal") for text in draw(bpy.context).labels)
    del objects[0].data["shprt"]["traversal"]           # as a bake from before the setting: watertight
    assert not any("traversal" in text for text in draw(bpy.context).labels)


def test_bvhtree_says_it_has_no_fast_traversal(scene):
    result = bake(_ground_and_box(scene), rays=8, backend="bvhtree", traversal="fast")
    assert result.backend == "bvhtree" and SLOW_BACKEND_WARNING in result.notes
    assert any("traversal 'fast'" in note and "BVHTree" in note for note in result.notes), result.notes
    assert not any("traversal" in note for note in bake(_ground_and_box(scene), rays=8, backend="bvhtree").notes)


@pytest.mark.slow
def test_a_fast_cluster_bake_equals_the_fast_bake(addon, tmp_path):
    """bake --cluster local:1 --traversal fast: the job it sends carries fast (what a Dask task does with it:
    tests/core/test_job_traversal.py), the attributes are the fast bake's and the report says fast."""
    pytest.importorskip("distributed", reason="--cluster needs the optional 'distributed' package")
    plain = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--traversal", "fast", "--save", tmp_path / "plain.blend")
    assert plain.returncode == 0, plain
    cluster = run_cli("bake", SAMPLE, "--rays", RAYS, "--seed", 5, "--traversal", "fast", "--cluster", "local:1",
                      "--save", tmp_path / "cluster.blend", "--report", tmp_path / "cluster.json")
    assert cluster.returncode == 0, cluster
    assert read_json(tmp_path / "cluster.json")["traversal"] == "fast"
    assert baked_attributes(tmp_path / "cluster.blend") == baked_attributes(tmp_path / "plain.blend")

"""Every note a command prints (``shprt: note: ...``) is in its report's ``notes``, in the order printed.

A sweep found the scene lights' notes (a light's node tree shprt cannot read) printed on
stderr but missing from ``bake --report`` and ``project-env --json``, and the world's notes
missing from the bake report too. One scene gives a note from each source: the world (a
packed environment image with negative texels, clamped and counted), a scene light (its
Emission's Color linked to a texture) and the bake itself (a zero-area triangle); the report
of bake, of apply-job and project-env's JSON must list exactly the notes the run printed.
"""

import bpy
import numpy as np
import pytest

from bake_scenes import grid, mesh_object, read_json, reset_blender, run_cli, save_blend
from light_scenes import add_light
from world_scenes import environment_world, float_image

pytestmark = pytest.mark.blender

RAYS = 8
WORLD_NOTE = "negative texel channel(s) clamped to 0"
LIGHT_NOTE = "light 'Textured' has a node tree shprt cannot read"
BAKE_NOTE = "zero-area triangle(s) ignored as occluders"


@pytest.fixture(scope="module")
def noted_blend(addon, tmp_path_factory):
    scene = reset_blender()
    grid(scene, "floor", segments=2)
    # A quad with one triangle of zero area (two corners at one place) above the floor.
    mesh_object(scene, "sliver", [(0, 0, 1), (1, 0, 1), (1, 1, 1), (1, 1, 1)], [(0, 1, 2), (1, 2, 3)])
    pixels = np.full((8, 16, 3), 0.5)
    pixels[2, 3, 0] = -1.0
    environment_world(scene, float_image("sky.exr", pixels))
    lamp = add_light(scene, 'POINT', "Textured", location=(0, 0, 3), energy=100.0)
    lamp.data.use_nodes = True
    tree = lamp.data.node_tree
    tree.links.new(tree.nodes.new('ShaderNodeTexNoise').outputs["Color"], tree.nodes["Emission"].inputs["Color"])
    return save_blend(tmp_path_factory.mktemp("notes") / "noted.blend")


def printed_notes(result):
    return [line[len("shprt: note: "):] for line in result.stderr.splitlines() if line.startswith("shprt: note: ")]


def assert_every_printed_note_reported(result, notes, *expected):
    assert result.returncode == 0, result
    printed = printed_notes(result)
    for part in expected:
        assert any(part in note for note in printed), (part, printed)
    assert notes == printed, (notes, printed)


def test_the_bake_report_holds_the_world_light_and_bake_notes(noted_blend, tmp_path):
    report = tmp_path / "r.json"
    result = run_cli("bake", noted_blend, "--rays", RAYS, "--report", report)
    assert_every_printed_note_reported(result, read_json(report)["notes"], WORLD_NOTE, LIGHT_NOTE, BAKE_NOTE)


def test_project_env_json_holds_the_world_and_light_notes(noted_blend, tmp_path):
    out = tmp_path / "env.json"
    result = run_cli("project-env", "--scene", noted_blend, "--json", out)
    assert_every_printed_note_reported(result, read_json(out)["notes"], WORLD_NOTE, LIGHT_NOTE)


def test_the_apply_job_report_holds_the_notes_it_printed(noted_blend, tmp_path):
    job, part, report = tmp_path / "job.npz", tmp_path / "part.npz", tmp_path / "r.json"
    assert run_cli("bake", noted_blend, "--rays", RAYS, "--export-job", job).returncode == 0
    assert run_cli("trace", job, "--chunk", "1/1", "--out", part).returncode == 0
    result = run_cli("apply-job", noted_blend, job, part, "--report", report)
    assert_every_printed_note_reported(result, read_json(report)["notes"], WORLD_NOTE, LIGHT_NOTE, BAKE_NOTE)
    # The job's notes (the export's) and apply-job's own reading of the same scene: each note once.
    assert len(set(printed_notes(result))) == len(printed_notes(result)), printed_notes(result)

"""The command line's output staging (shprt_addon/cli/outputs.py), without bpy: a run leaves all of its
outputs or none, and no staging folder, whatever fails and when."""

import os

import pytest

from shprt_addon.cli import outputs as outputs_module
from shprt_addon.cli.errors import CommandError
from shprt_addon.cli.outputs import Outputs


def _write(path, text="x"):
    with open(path, "w") as f:
        f.write(text)


def test_commit_renames_every_staged_file_and_leaves_no_staging(tmp_path):
    with Outputs() as outputs:
        outputs.plan("--a", str(tmp_path / "a.json"))
        outputs.plan("--b", str(tmp_path / "b.json"))
        _write(outputs.staging_path("--a"), "A")
        _write(outputs.staging_path("--b"), "B")
        written = outputs.commit()
    assert written == [str(tmp_path / "a.json"), str(tmp_path / "b.json")]
    assert sorted(os.listdir(tmp_path)) == ["a.json", "b.json"]
    assert (tmp_path / "a.json").read_text() == "A"


def test_a_rename_that_fails_removes_the_outputs_already_renamed(tmp_path, monkeypatch):
    """The second rename fails (a full disk, say): the first output, already in place, is removed again."""
    real_replace, calls = os.replace, []

    def failing_replace(source, destination):
        calls.append(destination)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", destination)
        real_replace(source, destination)

    monkeypatch.setattr(outputs_module.os, "replace", failing_replace)
    with pytest.raises(CommandError, match="none was kept"):
        with Outputs() as outputs:
            outputs.plan("--a", str(tmp_path / "a.json"))
            outputs.plan("--b", str(tmp_path / "b.json"))
            _write(outputs.staging_path("--a"))
            _write(outputs.staging_path("--b"))
            outputs.commit()
    assert len(calls) == 2 and os.listdir(tmp_path) == []


def test_a_failure_before_the_commit_removes_staging_and_the_folders_made(tmp_path):
    """An exception inside the block (the bake failed) leaves nothing: no staging, no folder planning made."""
    with pytest.raises(RuntimeError):
        with Outputs() as outputs:
            outputs.plan("--a", str(tmp_path / "new" / "deeper" / "a.json"))
            _write(outputs.staging_path("--a"))
            raise RuntimeError("the bake failed")
    assert os.listdir(tmp_path) == []


def test_an_output_never_written_fails_the_commit_and_keeps_nothing(tmp_path):
    with pytest.raises(CommandError, match="--b"):
        with Outputs() as outputs:
            outputs.plan("--a", str(tmp_path / "a.json"))
            outputs.plan("--b", str(tmp_path / "b.json"))
            _write(outputs.staging_path("--a"))
            outputs.commit()
    assert os.listdir(tmp_path) == []


def test_an_output_naming_an_input_is_refused_under_any_spelling(tmp_path):
    """The same file through '..', a symlink or a hard link is the input; --save may replace it when told."""
    source = tmp_path / "in.blend"
    _write(source, "the user's scene")
    (tmp_path / "sub").mkdir()
    os.symlink(source, tmp_path / "link.blend")
    os.link(source, tmp_path / "hard.blend")
    for spelling in (source, tmp_path / "sub" / ".." / "in.blend", tmp_path / "link.blend", tmp_path / "hard.blend"):
        with pytest.raises(CommandError, match=r"^--report '.*' names this command's input FILE.blend"):
            with Outputs([("FILE.blend", str(source)), ("--hdri", None)]) as outputs:
                outputs.plan("--report", str(spelling))
    with Outputs([("FILE.blend", str(source))]) as outputs:
        outputs.plan("--save", str(source), may_replace=("FILE.blend",))
        _write(outputs.staging_path("--save"), "baked")
        outputs.commit()
    assert source.read_text() == "baked"


def test_two_flags_naming_one_file_through_a_symlink_are_refused(tmp_path):
    _write(tmp_path / "r.json")
    os.symlink(tmp_path / "r.json", tmp_path / "link.json")
    with pytest.raises(CommandError, match="--b and --a name the same file"):
        with Outputs() as outputs:
            outputs.plan("--a", str(tmp_path / "r.json"))
            outputs.plan("--b", str(tmp_path / "link.json"))


def test_a_companion_file_onto_an_input_fails_the_commit_and_keeps_everything(tmp_path):
    """A .gltf's .bin named like an input (checked at the commit, when the exporter has named it): nothing moves."""
    _write(tmp_path / "scene.bin", "an input")
    with pytest.raises(CommandError, match="scene.bin' names this command's input PART.npz"):
        with Outputs([("PART.npz", str(tmp_path / "scene.bin"))]) as outputs:
            outputs.plan("--gltf", str(tmp_path / "scene.gltf"))
            _write(outputs.staging_path("--gltf"), "{}")
            _write(os.path.join(os.path.dirname(outputs.staging_path("--gltf")), "scene.bin"), "buffer")
            outputs.commit()
    assert sorted(os.listdir(tmp_path)) == ["scene.bin"] and (tmp_path / "scene.bin").read_text() == "an input"

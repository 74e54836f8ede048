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

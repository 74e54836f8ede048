"""Every command's --help prints and exits 0, through the command a user runs: help built from the
lists' descriptions (raytrace/traversal.py, ...) must not break argparse's %-formatting (a '%' in a
description once made `bake --help` crash)."""

import pytest

from bake_scenes import run_cli
from shprt_addon.cli import build_parser, help_text

pytestmark = pytest.mark.blender

COMMANDS = ("project-env", "bake", "render-preview", "trace", "apply-job")


def test_the_command_list_is_every_command():
    import argparse
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert tuple(sub.choices) == COMMANDS


@pytest.mark.parametrize("command", COMMANDS)
def test_help_prints_and_exits_0(command):
    result = run_cli(command, "--help")
    assert result.returncode == 0, result
    assert result.stdout.startswith("usage: python -m shprt_addon " + command), result.stdout[:200]
    assert "Traceback" not in result.stderr


def test_bake_help_shows_the_traversal_descriptions_with_their_percent_signs():
    result = run_cli("bake", "--help")
    text = " ".join(result.stdout.split())
    assert "8% with Fast" in text and "--traversal" in text


def test_help_text_doubles_percent_signs():
    assert help_text("8% of 100%") == "8%% of 100%%"

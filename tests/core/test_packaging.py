"""The extension's manifest: Blender's own validator accepts the staged folder; versions agree."""

import importlib.util
import os
import re
import subprocess
import sys

import pytest

from conftest import REPO


def bpy_folder():
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        pytest.skip("the bpy module is not installed, so Blender's extension validator is not here")
    return os.path.dirname(spec.origin)


def manifest_version():
    with open(os.path.join(REPO, "blender_manifest.toml")) as f:
        return re.search(r'^version = "([^"]+)"', f.read(), re.M).group(1)


def test_package_version_equals_manifest_version():
    import shprt_addon
    assert shprt_addon.__version__ == manifest_version()


def test_blender_validator_accepts_the_staged_extension(tmp_path):
    """tools/stage_extension.py puts __init__.py beside the manifest; blender_ext.py validate says so, tags included."""
    folder = bpy_folder()
    cli = os.path.join(folder, "5.0", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")
    tags = os.path.join(folder, "5.0", "scripts", "modules", "_bpy_internal", "extensions", "tags.py")
    staged = tmp_path / "extension"
    subprocess.run([sys.executable, os.path.join(REPO, "tools", "stage_extension.py"), str(staged)],
                   check=True, capture_output=True)
    assert (staged / "__init__.py").exists() and (staged / "blender_manifest.toml").exists()
    assert not list(staged.rglob("__pycache__"))
    result = subprocess.run([sys.executable, cli, "validate", str(staged), "--valid-tags", tags],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Success" in result.stdout

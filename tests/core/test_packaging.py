"""The extension's manifest: Blender's own validator accepts the staged folder; versions agree."""

import importlib.util
import os
import platform as platform_module
import re
import shutil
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


@pytest.mark.blender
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


def load_builder():
    spec = importlib.util.spec_from_file_location("build_extension", os.path.join(REPO, "tools", "build_extension.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FAKE_WHEEL_TAGS = {"linux-x64": "manylinux_2_27_x86_64.manylinux_2_28_x86_64", "windows-x64": "win_amd64",
                   "macos-arm64": "macosx_13_0_arm64", "macos-x64": "macosx_13_0_x86_64"}


@pytest.mark.blender
def test_build_splits_platforms_from_a_cache_without_the_network(tmp_path):
    """tools/build_extension.py with a pre-filled wheel cache (stand-in wheels, so no download):
    one zip per platform, each with its own wheel alone, and the repository's manifest untouched."""
    import zipfile
    bpy_folder()
    builder = load_builder()
    version = builder.pinned_version("embreex")
    cache = tmp_path / "cache"
    for platform, tag in FAKE_WHEEL_TAGS.items():
        (cache / platform).mkdir(parents=True)
        with zipfile.ZipFile(cache / platform / f"embreex-{version}-cp311-cp311-{tag}.whl", "w") as z:
            z.writestr("embreex/__init__.py", f"# stand-in for {platform}\n")
    with open(os.path.join(REPO, "blender_manifest.toml")) as f:
        manifest_before = f.read()
    lines = []
    zips = builder.build(str(tmp_path / "dist"), list(FAKE_WHEEL_TAGS), str(tmp_path / "stage"), str(cache),
                         log=lines.append)
    assert sorted(os.path.basename(p) for p in zips.values()) == sorted(
        f"shprt-{manifest_version()}-{p.replace('-', '_')}.zip" for p in FAKE_WHEEL_TAGS)
    assert all(line.startswith("cached") for line in lines[:4]), lines
    for platform, path in zips.items():
        with zipfile.ZipFile(path) as z:
            wheels = [n for n in z.namelist() if n.endswith(".whl")]
        assert wheels == [f"wheels/embreex-{version}-cp311-cp311-{FAKE_WHEEL_TAGS[platform]}.whl"], (platform, wheels)
    # The packet loop's library: in the linux-x64 zip where this machine could compile it, in no other.
    compiled = any(line.startswith("native     raytrace/") for line in lines)
    assert compiled == (sys.platform.startswith("linux") and platform_module.machine() == "x86_64"
                        and shutil.which(os.environ.get("CC", "cc")) is not None), lines
    for platform, path in zips.items():
        with zipfile.ZipFile(path) as z:
            libraries = [n for n in z.namelist() if n.endswith(".so")]
        assert libraries == ([builder.NATIVE_LIBRARY] if platform == "linux-x64" and compiled else []), (platform, libraries)
    with open(os.path.join(REPO, "blender_manifest.toml")) as f:
        assert f.read() == manifest_before


def test_wheel_platform_names_follow_blenders_mapping():
    builder = load_builder()
    assert builder.wheel_platforms("embreex-1-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl") == {"linux-x64"}
    assert builder.wheel_platforms("x-1-cp311-cp311-macosx_10_9_universal2.whl") == {"macos-arm64", "macos-x64"}
    assert builder.wheel_platforms("x-1-cp311-cp311-macosx_13_0_x86_64.whl") == {"macos-x64"}
    assert builder.wheel_platforms("x-1-cp311-cp311-win_amd64.whl") == {"windows-x64"}
    assert builder.wheel_platforms("x-1-py3-none-any.whl") == set(builder.PIP_PLATFORMS)
    assert builder.wheel_platforms("x-1-cp311-cp311-manylinux2014_aarch64.whl") == set()


@pytest.mark.blender
def test_the_zip_check_refuses_a_compiled_library_where_none_belongs(tmp_path):
    """check_zip's own negative cases: a Linux .so in another platform's zip, or none where one was built."""
    import zipfile
    builder = load_builder()
    wheel = tmp_path / "embreex-1-cp311-cp311-win_amd64.whl"
    wheel.write_bytes(b"stand-in")
    manifest = 'id = "shprt"\n[build.generated]\nplatforms = ["windows-x64"]\n'
    path = tmp_path / "planted.zip"
    with zipfile.ZipFile(path, "w") as z:
        for name, text in (("__init__.py", ""), ("blender_manifest.toml", manifest), (f"wheels/{wheel.name}", "x"),
                           (builder.NATIVE_LIBRARY, "x")):
            z.writestr(name, text)
    assert any("compiled libraries" in p for p in builder.check_zip(str(path), "windows-x64", str(wheel), 0))
    assert not any("compiled libraries" in p
                   for p in builder.check_zip(str(path), "windows-x64", str(wheel), 0, native=True))

"""The built extension installs and works as Blender installs it: bl_ext.user_default.shprt.

One subprocess (bpy imports once per process) with BLENDER_USER_RESOURCES in a temp
folder installs the linux zip with package_install_files, then bakes through the
installed module's operator and its ``blender -c shprt`` handler, with the venv's own
embreex hidden so that the zip's wheel is the one used. About 5 s; the first run
downloads the embreex wheel (15 MB) into build/wheel-cache and skips if it cannot.
"""

import importlib.util
import os
import platform
import sys
import zipfile

import pytest
from script_runner import HERE, REPO, SCRIPTS, run_result

pytestmark = pytest.mark.blender

PLATFORM = "linux-x64"


def load_builder():
    spec = importlib.util.spec_from_file_location("build_extension", os.path.join(REPO, "tools", "build_extension.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    """The linux-x64 zip built now from the working tree (the wheel from the cache)."""
    if not (sys.platform.startswith("linux") and platform.machine() == "x86_64"):
        pytest.skip("the installed wheel is the linux-x64 one, so installing needs linux x86_64")
    builder = load_builder()
    folder = tmp_path_factory.mktemp("package")
    try:
        zips = builder.build(str(folder / "dist"), [PLATFORM], str(folder / "stage"),
                             os.path.join(REPO, "build", "wheel-cache"), log=lambda line: None)
    except builder.DownloadError as error:
        pytest.skip(f"cannot fetch the embreex wheel from PyPI: {error}")
    return zips[PLATFORM]


def test_the_zip_installs_enables_and_bakes(linux_zip, tmp_path):
    resources, work = tmp_path / "user_resources", tmp_path / "work"
    resources.mkdir(), work.mkdir()
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(resources)}
    env.pop("PYTHONPATH", None)          # so that the repository's shprt_addon is not importable
    r = run_result([sys.executable, os.path.join(SCRIPTS, "install_extension.py"),
                    linux_zip, str(work), HERE], cwd=str(work), env=env)
    assert r["install"] == ["FINISHED"]
    assert r["enabled"], "bl_ext.user_default.shprt is not in preferences.addons after the install"
    assert r["module_file"] and r["module_file"].startswith(str(resources)), r["module_file"]
    assert r["wheel_installed"], "the zip's embreex wheel was not installed into extensions/.local"
    assert "cli command 'shprt'" in r["hooks_enabled"], r["hooks_enabled"]
    assert r["bake_operator_module"].startswith("bl_ext.user_default.shprt.")
    assert r["bake"] == ["FINISHED"]
    assert r["baked"] == {"Grid": True, "Cube": True}, "SHPRT_T0 missing after bpy.ops.shprt.bake()"
    assert r["embreex_file"] and r["embreex_file"].startswith(str(resources)), \
        f"the bake did not use the shipped embreex: {r['embreex_file']}"
    with zipfile.ZipFile(linux_zip) as z:
        ships_packets = load_builder().NATIVE_LIBRARY in z.namelist()
    if ships_packets:
        assert r["packet_library"] and r["packet_library"].startswith(str(resources)), r["packet_library"]
        assert r["packet_loop"], "the zip's packet loop did not load in the installed extension"
    else:
        assert r["packet_library"] is None and not r["packet_loop"]
    assert r["cli_handle_set"]
    assert r["cli_bake"] == 0 and r["cli_baked"] == {"Grid": True, "Cube": True}
    assert r["cli_usage_error"] == 2, "a usage error must come back as status 2, not a SystemExit"
    assert r["still_enabled"]
    assert r["hooks_disabled"] == [], f"left behind after disabling: {r['hooks_disabled']}"
    assert not r["repo_package_imported"], "the repository's shprt_addon was imported: not a test of the zip"

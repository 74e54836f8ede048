"""Blender-side test set-up: one bpy per process, the add-on registered once, a clean state per test.

bpy can be imported only once per process (docs/NOTES-blender.md), so every test here
shares this process; tests that need a fresh Blender run ``python -m shprt_addon``
as a subprocess instead.
"""

import os
import sys

import pytest

bpy = pytest.importorskip("bpy", reason="the Blender-side tests need the bpy module")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def pytest_configure(config):
    # World.use_nodes warns of its removal in 6.0 on every read; the reader must
    # still read it for 4.2 (docs/NOTES-blender.md). The warning says nothing about shprt.
    config.addinivalue_line("filterwarnings", "ignore:'World.use_nodes' is expected:DeprecationWarning")
    # Material.use_nodes likewise: the preview materials still set it for Blender 4.2.
    config.addinivalue_line("filterwarnings", "ignore:'Material.use_nodes' is expected:DeprecationWarning")


@pytest.fixture(scope="session")
def addon():
    """The add-on's Blender layer, registered once for the session (and unregistered after)."""
    from shprt_addon.blender.ui import registration
    registered_here = not registration.is_registered()
    if registered_here:
        registration.register()
    yield registration
    if registered_here and registration.is_registered():
        registration.unregister()


@pytest.fixture
def scene(addon):
    """An empty Blender (no objects, no world) with Cycles on the CPU: the active scene."""
    bpy.ops.wm.read_homefile(use_empty=True)
    current = bpy.context.scene
    current.render.engine = 'CYCLES'
    current.cycles.device = 'CPU'
    assert current.world is None and len(current.objects) == 0
    return current


@pytest.fixture
def cli():
    """Run ``python -m shprt_addon ARGS`` in a fresh process (bpy imports once per process)."""
    import subprocess

    def run(*args, timeout=180):
        return subprocess.run([sys.executable, "-m", "shprt_addon", *map(str, args)], cwd=REPO,
                              capture_output=True, text=True, timeout=timeout)
    return run


# ----------------------------------------------------------------------------- glTF exports
# The builds live in gltf_files.py and viewer_browser.py (helper modules, imported here when a
# test first asks); the fixtures are here so that no test module imports a fixture by name.

@pytest.fixture(scope="session")
def exports(tmp_path_factory):
    """The test scene baked and exported with every method (gltf_files.method_exports)."""
    import gltf_files
    return gltf_files.method_exports(str(tmp_path_factory.getbasetemp() / "gltf_methods"))


@pytest.fixture(scope="session")
def sides(addon, exports):
    """The Blender side of every export (gltf_files.blender_sides); needs the add-on for scene.shprt."""
    import gltf_files
    return gltf_files.blender_sides(exports)


@pytest.fixture(scope="session")
def gltf_hooks(addon):
    """shprt enabled as an add-on, so that Blender's glTF exporter calls its hooks."""
    import gltf_files
    return gltf_files.enable_shprt_addon()


@pytest.fixture(scope="session")
def validator():
    """The Khronos glTF-Validator's module folder (installed once); skips when node is absent."""
    import gltf_files
    return gltf_files.validator_folder()


# ----------------------------------------------------------------------------- the viewer in a browser

@pytest.fixture(scope="session")
def chromium():
    """/usr/bin/chromium (apt-get installs Debian's chromium when it is missing; else a skip saying why)."""
    import viewer_browser
    return viewer_browser.ensure_chromium()


@pytest.fixture(scope="session")
def viewer_modules():
    """viewer/node_modules as the lockfile pins it (npm ci when needed)."""
    import viewer_browser
    return viewer_browser.ensure_node_modules()


@pytest.fixture(scope="session")
def samples_folder(tmp_path_factory):
    """The session's folder of sample exports, served under /_data/."""
    return str(tmp_path_factory.getbasetemp() / "viewer_samples")

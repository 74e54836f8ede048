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

"""Registering and unregistering, several times in one process, leaves nothing behind.

Checked in a subprocess (the session's add-on stays registered for the other tests)
by tests/blender/scripts/register_cycles.py, which looks at what is hooked into
Blender by module rather than by name (addon_state.py): classes, scene.shprt and other
``shprt*`` properties, bpy.app.handlers, timers, menu draw functions, the ``shprt``
CLI command. So handlers and timers added later are covered without a change here.
"""

import os
import sys

import pytest

from script_runner import REPO, SCRIPTS, run_result

pytestmark = pytest.mark.blender

#: What must be there while registered: proof that the checks can see anything at all.
EXPECTED_WHILE_REGISTERED = ["class bpy.types.SHPRT_OT_bake", "class bpy.types.SHPRT_PT_main",
                             "property bpy.types.Scene.shprt", "cli command 'shprt'"]


def test_register_unregister_cycles_leave_nothing_behind(tmp_path):
    r = run_result([sys.executable, os.path.join(SCRIPTS, "register_cycles.py"), REPO], cwd=str(tmp_path))
    assert r["before"] == []
    assert len(r["cycles"]) == 6
    for i, cycle in enumerate(r["cycles"]):
        what = f"cycle {i} ({cycle['how']})"
        assert cycle.get("enabled", True), f"{what}: addon_utils.enable failed"
        missing = [item for item in EXPECTED_WHILE_REGISTERED if item not in cycle["during"]]
        assert not missing, f"{what}: not registered: {missing}"
        assert cycle["after"] == [], f"{what}: left behind after unregistering: {cycle['after']}"

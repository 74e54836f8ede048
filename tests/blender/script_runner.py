"""Running a tests/blender/scripts/ body in its own process (bpy imports once per process)."""

import json
import os
import subprocess

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "scripts")


def run_result(command, **kwargs):
    """Run a script; its ``RESULT {json}`` line as a dict, or a test failure showing its output."""
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, **kwargs)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, f"exit {done.returncode}\n{done.stdout[-4000:]}\n{done.stderr[-4000:]}"
    return json.loads(lines[-1][len("RESULT "):])

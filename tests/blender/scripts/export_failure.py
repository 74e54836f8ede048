"""Body of test_cli_paths.test_exporter_failure_prints_no_traceback, in its own process so that the
exporter's own stderr is the process's file descriptor 2, as under the command line.

Argv: an output folder. Prints ``RESULT {json}`` with the CommandError's message."""

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))))

import bpy  # noqa: E402

from shprt_addon import cli  # noqa: E402

cli._ensure_enabled()
bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.mesh.primitive_cube_add()
message = None
try:
    cli.export_gltf(os.path.join(sys.argv[1], "x" * 300 + ".glb"))   # the exporter fails: name too long
except cli.CommandError as error:
    message = str(error)
sys.stdout.flush()
print("RESULT " + json.dumps({"message": message}))

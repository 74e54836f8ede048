"""--quiet's stdout filter (cli/native_output.py): whole shprt lines pass, Blender's do not, and the
stream keeps working for whoever kept it (a logging handler) once the command is over."""

import io
import os
import subprocess
import sys

from shprt_addon.cli.native_output import OwnLinesOnly

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_only_whole_shprt_lines_pass_however_they_are_written():
    out = io.StringIO()
    stream = OwnLinesOnly(out)
    for piece in ("shprt: ba", "ked 3 object(s)\nRead blend: x\n", "INFO: Starting glTF\nshprt: wrote a", ".glb", "\n"):
        stream.write(piece)
    stream.write("  shprt: not at the start\n")
    assert out.getvalue() == "shprt: baked 3 object(s)\nshprt: wrote a.glb\n"


def test_a_last_unterminated_shprt_line_is_kept_and_then_everything_passes():
    out, after = io.StringIO(), io.StringIO()
    stream = OwnLinesOnly(out)
    stream.write("shprt: wrote b.json")
    stream.release(after)
    assert out.getvalue() == "shprt: wrote b.json"
    stream.write("INFO: a later export's line\n")
    assert after.getvalue() == "INFO: a later export's line\n"


def test_quiet_silences_what_is_written_below_python_and_puts_stdout_back():
    """Descriptor 1 (where Blender's C code prints) is the null device inside, and the original after."""
    script = ("import os, sys\n"
              "from shprt_addon.cli.native_output import QuietOutput\n"
              "with QuietOutput(True):\n"
              "    os.write(1, b'Read blend: from C\\n')\n"
              "    print('INFO: from Python')\n"
              "    print('shprt: kept')\n"
              "print('after')\n"
              "os.write(1, b'after, from C\\n')\n")
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["shprt: kept", "after", "after, from C"]

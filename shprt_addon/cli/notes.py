"""The notes of one run: each printed on stderr (``shprt: note: ...``) and kept, so that the run's
report (bake's and apply-job's ``--report``, project-env's ``--json``) lists every note it printed,
wherever in the run it came from (the world, a scene light, the bake itself)."""

import sys

_printed = []


def reset():
    """Forget the notes of an earlier run (main() calls it: ``blender -c shprt`` may run several)."""
    _printed.clear()


def print_notes(notes):
    """Print each note of ``notes`` (an iterable of str) on stderr and keep it for the report."""
    for note in notes:
        print(f"shprt: note: {note}", file=sys.stderr)
        _printed.append(note)


def printed():
    """Every note printed since reset(), in the order printed (a new list)."""
    return list(_printed)

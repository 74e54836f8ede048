"""The command line's one kind of failure: bad input, reported as one line, exit status 2."""

EXIT_BAD_INPUT = 2


class CommandError(Exception):
    """Bad input to a command: reported as one line on stderr (``shprt: error: ...``), exit status 2."""

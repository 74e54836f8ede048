"""``python -m shprt_addon CMD ...``: the headless command line (see cli.py)."""

import sys

from .cli import main

sys.exit(main())

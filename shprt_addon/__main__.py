"""``python -m shprt_addon CMD ...``: the headless command line (see cli.py)."""

import sys

from .cli import main

# Guarded: multiprocessing's spawn (Dask's LocalCluster workers) imports this module as
# __mp_main__ in every worker process, which must not run the command line again.
if __name__ == "__main__":
    sys.exit(main())

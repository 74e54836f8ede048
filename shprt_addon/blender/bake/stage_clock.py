"""Wall-clock seconds of each stage of a bake (the report's ``stages``).

Every later change to the bake's speed is measured where it acts: the stages are
timed with time.perf_counter in the bake itself (bake_job.BakeJob), not guessed
from the total.
"""

import time
from contextlib import contextmanager

#: The report's ``stages`` keys, in the order a bake runs them (docs/INTERFACE.md):
#: reading the scene into arrays; hashing what the bake saw (staleness fingerprints);
#: building the ray scene (Embree's BVH); tracing shadow rays; projecting them onto SH
#: (with the ray set-up and the rotation to world space); quantizing (the codec and
#: the report's figures of the transfer, the metadata); writing the attributes.
STAGES = ("reading", "hashing", "building", "tracing", "projecting", "quantizing", "writing")


class StageClock:
    """Seconds per stage (``seconds``: {name: float}, every name of STAGES), added up over a bake."""

    def __init__(self):
        self.seconds = dict.fromkeys(STAGES, 0.0)

    @contextmanager
    def stage(self, name):
        """Time the block as stage ``name`` (one of STAGES)."""
        if name not in self.seconds:
            raise KeyError(f"unknown bake stage {name!r}")
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def add(self, name, seconds):
        """Add seconds measured elsewhere (the split of tracing and projecting) to stage ``name``."""
        self.seconds[name] += max(0.0, float(seconds))

"""Shared test set-up: the repository root on sys.path, markers, data locations."""

import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH_DATA = os.path.join(REPO, "benchmarks", "data")
if REPO not in sys.path:
    sys.path.insert(0, REPO)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a long test (Cycles bakes, large images); run with -m slow")
    config.addinivalue_line("markers", "blender: needs the bpy module")


@pytest.fixture
def bench_data():
    """Path of benchmarks/data (third-party meshes and probes); skips the test with a reason if it is absent."""
    if not os.path.isdir(BENCH_DATA):
        pytest.skip(f"test data folder {BENCH_DATA} is absent (benchmarks/data/README.md lists its files)")
    return BENCH_DATA

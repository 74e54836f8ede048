"""Shared test set-up: the repository root on sys.path, markers, data locations."""

import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED_DATA = os.path.join(os.path.dirname(REPO), "shared", "data")
if REPO not in sys.path:
    sys.path.insert(0, REPO)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a long test (Cycles bakes, large images); run with -m slow")
    config.addinivalue_line("markers", "blender: needs the bpy module")


@pytest.fixture
def shared_data():
    """Path of ../shared/data; skips the test with a reason when it is not beside the clone."""
    if not os.path.isdir(SHARED_DATA):
        pytest.skip(f"test data folder {SHARED_DATA} is absent")
    return SHARED_DATA

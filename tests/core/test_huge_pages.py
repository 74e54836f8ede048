"""core/bake/huge_pages.py: numpy's and the process's huge pages are off within a bake and restored after."""

import sys
import threading

import numpy as np
import pytest

from shprt_addon.core.bake import huge_pages
from shprt_addon.core.bake.huge_pages import huge_pages_requested, without_huge_pages, without_huge_pages_during

OFF = (False, False)


@pytest.fixture(params=[True, False], ids=["on-before", "off-before"])
def before(request):
    """Both switches set to the parameter before the test (where they exist), put back after."""
    saved = huge_pages_requested()
    state = tuple(None if on is None else request.param for on in saved)
    huge_pages._set(state)
    yield state
    huge_pages._set(saved)


def _off(state):
    return tuple(None if on is None else False for on in state)


def test_numpy_has_its_switch():
    """numpy 1.26 (and 2.x, as numpy._core) has the switch: the tests below test it."""
    numpy_on, _ = huge_pages_requested()
    assert numpy_on is not None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="transparent huge pages are Linux's")
def test_the_process_switch_exists_on_linux():
    """prctl's PR_GET_THP_DISABLE exists since Linux 3.15; a sandbox that forbids prctl skips, with
    the bake then leaving the process's huge pages alone (core/bake/huge_pages.py)."""
    if huge_pages._prctl() is None:
        pytest.skip("prctl(PR_GET_THP_DISABLE) is not available in this sandbox")
    _, process_on = huge_pages_requested()
    assert process_on in (True, False)


def test_off_inside_and_restored_after(before):
    with without_huge_pages():
        assert huge_pages_requested() == _off(before)
        np.ones(1 << 20)            # an 8 MB array: numpy would ask for huge pages here
    assert huge_pages_requested() == before


def test_restored_after_an_error(before):
    with pytest.raises(RuntimeError):
        with without_huge_pages():
            raise RuntimeError("a failed bake")
    assert huge_pages_requested() == before


def test_overlapping_bakes_restore_only_when_the_last_leaves(before):
    """A modal bake's run() in a worker thread may overlap another bake's phase."""
    inside, leave = threading.Event(), threading.Event()

    def other_bake():
        with without_huge_pages():
            inside.set()
            leave.wait(5)

    worker = threading.Thread(target=other_bake)
    worker.start()
    inside.wait(5)
    with without_huge_pages():
        pass
    assert huge_pages_requested() == _off(before)       # the other bake is still inside
    leave.set()
    worker.join()
    assert huge_pages_requested() == before


def test_the_decorator_keeps_the_result_and_name(before):
    @without_huge_pages_during
    def phase(x):
        """doc"""
        return huge_pages_requested(), x

    assert phase(3) == (_off(before), 3)
    assert phase.__name__ == "phase" and phase.__doc__ == "doc"

"""core/bake/huge_pages.py: numpy's huge-page requests are off within a bake and restored after."""

import threading

import numpy as np
import pytest

from shprt_addon.core.bake import huge_pages
from shprt_addon.core.bake.huge_pages import huge_pages_requested, without_huge_pages, without_huge_pages_during

pytestmark = pytest.mark.skipif(huge_pages._switch() is None, reason="this numpy has no huge-page switch")


@pytest.fixture(params=[True, False], ids=["on-before", "off-before"])
def before(request):
    switch = huge_pages._switch()
    previous = switch(request.param)
    yield request.param
    switch(previous)


def test_off_inside_and_restored_after(before):
    with without_huge_pages():
        assert huge_pages_requested() is False
        np.ones(1 << 20)            # a 8 MB array: numpy would ask for huge pages here
    assert huge_pages_requested() is before


def test_restored_after_an_error(before):
    with pytest.raises(RuntimeError):
        with without_huge_pages():
            raise RuntimeError("a failed bake")
    assert huge_pages_requested() is before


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
    assert huge_pages_requested() is False       # the other bake is still inside
    leave.set()
    worker.join()
    assert huge_pages_requested() is before


def test_the_decorator_keeps_the_result_and_name():
    @without_huge_pages_during
    def phase(x):
        """doc"""
        return huge_pages_requested(), x

    assert phase(3) == (False, 3)
    assert phase.__name__ == "phase" and phase.__doc__ == "doc"

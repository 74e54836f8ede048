"""A bake's phases run without transparent huge pages (core/bake/huge_pages.py), and the
process's settings are as before once the bake has finished or failed."""

import pytest

from bake_scenes import bake, grid, uv_sphere
from shprt_addon.blender.bake import bake_job
from shprt_addon.core.bake import huge_pages
from shprt_addon.core.bake.huge_pages import huge_pages_requested

pytestmark = pytest.mark.blender


@pytest.fixture
def requested_before():
    """Both switches on before the bake (where they exist), put back after."""
    saved = huge_pages_requested()
    state = tuple(None if on is None else True for on in saved)
    huge_pages._set(state)
    yield state
    huge_pages._set(saved)


def _spy(monkeypatch, name, seen):
    original = getattr(bake_job, name)

    def spy(*args, **kwargs):
        seen[name] = huge_pages_requested()
        return original(*args, **kwargs)
    monkeypatch.setattr(bake_job, name, spy)


def test_reading_tracing_and_writing_run_without_huge_pages(scene, monkeypatch, requested_before):
    seen = {}
    for name in ("read_bake_inputs", "bake_mesh_transfer", "write_bakes"):
        _spy(monkeypatch, name, seen)
    ground = grid(scene, "ground", segments=4)
    ball = uv_sphere(scene, "ball", location=(0, 0, 0.6))
    bake([ground, ball], rays=16)
    off = tuple(None if on is None else False for on in requested_before)
    assert seen == {"read_bake_inputs": off, "bake_mesh_transfer": off, "write_bakes": off}
    assert huge_pages_requested() == requested_before


def test_a_failed_bake_restores_the_setting(scene, monkeypatch, requested_before):
    def fail(*args, **kwargs):
        raise RuntimeError("tracing failed")
    monkeypatch.setattr(bake_job, "bake_mesh_transfer", fail)
    ground = grid(scene, "ground", segments=4)
    with pytest.raises(RuntimeError, match="tracing failed"):
        bake([ground], rays=16)
    assert huge_pages_requested() == requested_before

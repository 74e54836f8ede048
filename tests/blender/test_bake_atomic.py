"""A failed or cancelled bake leaves every mesh and object exactly as it was.

Each test bakes once, records everything a bake may touch (attribute bytes, domains,
types, metadata, active colors; for objects their mesh and modifiers), then makes
a second bake fail or cancel and compares bit for bit.
"""

import bpy
import pytest

from shprt_addon.blender.scene import attributes as bake_attributes
from shprt_addon.blender.scene.bake_inputs import BakeInputError
from shprt_addon.core.bake.transfer import BakeCancelled
from bake_scenes import bake, cube, grid, mesh_object, snapshot, transfer_of

pytestmark = pytest.mark.blender

#: Rays per vertex for the second bake: 1024 makes several blocks of the 289-vertex grid
#: (the core packs DEFAULT_RAYS_PER_BLOCK rays into a block), so a cancel can land between them.
MANY_BLOCK_RAYS = 1024


def _baked_pair(scene):
    """A grid and a cube baked once (different settings from the second bake, so a leak would show)."""
    ground = grid(scene, "ground", segments=16, size=2.0)
    box = cube(scene, "box", size=0.5, location=(0, 0, 0.4))
    bake([ground, box], bands=2, rays=32, seed=1)
    return ground, box


def _state(objects):
    return {o.name: (o.data.name, snapshot(o.data), [(m.name, m.type) for m in o.modifiers]) for o in objects}


class CancelAfter:
    """should_cancel: False for the first ``calls`` calls, True afterwards; counts its calls."""

    def __init__(self, calls):
        self.allowed, self.calls = calls, 0

    def __call__(self):
        self.calls += 1
        return self.calls > self.allowed


@pytest.mark.parametrize("workers", [1, 2])
def test_cancel_after_the_first_block_changes_nothing(scene, workers):
    """should_cancel turning True after the first block raises BakeCancelled, after some tracing was done, and
    every attribute, the metadata and the active colors of both meshes are unchanged bit for bit."""
    ground, box = _baked_pair(scene)
    before = _state([ground, box])
    cancel = CancelAfter(1)
    with pytest.raises(BakeCancelled):
        bake([ground, box], rays=MANY_BLOCK_RAYS, should_cancel=cancel, workers=workers)
    assert cancel.calls >= 2, "the cancel must come after the first block, not before any"
    assert _state([ground, box]) == before


def test_cancel_in_the_second_object_changes_the_first_neither(scene):
    """A cancel that lands after the first object's bake finished (during the second's) still writes nothing:
    writing waits until every object is done."""
    ground, box = _baked_pair(scene)
    before = _state([ground, box])
    blocks_of_ground = []

    def cancel_when_box_starts():
        return len(blocks_of_ground) > 0 and blocks_of_ground[-1] >= len(ground.data.vertices)

    with pytest.raises(BakeCancelled):
        bake([ground, box], rays=MANY_BLOCK_RAYS, workers=1, should_cancel=cancel_when_box_starts,
             progress=lambda done, total: blocks_of_ground.append(done))
    assert blocks_of_ground and blocks_of_ground[-1] >= len(ground.data.vertices)
    assert _state([ground, box]) == before


def test_progress_callback_that_raises_changes_nothing(scene):
    """An exception from the progress callback (a UI gone away, a user interrupt) propagates as itself and
    leaves both meshes as they were."""
    ground, box = _baked_pair(scene)
    before = _state([ground, box])

    def progress(done, total):
        raise KeyboardInterrupt("stop")

    with pytest.raises(KeyboardInterrupt):
        bake([ground, box], rays=MANY_BLOCK_RAYS, workers=1, progress=progress)
    assert _state([ground, box]) == before


def test_bad_second_object_writes_nothing_to_the_good_one(scene):
    """A bake of [good, bad] where bad has no faces raises BakeInputError and the good object keeps its earlier
    bake exactly."""
    ground, box = _baked_pair(scene)
    bad = mesh_object(scene, "bad", [(0, 0, 0), (1, 0, 0)], [], edges=[(0, 1)])
    before = _state([ground, box, bad])
    with pytest.raises(BakeInputError, match="'bad'"):
        bake([ground, box, bad], rays=64)
    assert _state([ground, box, bad]) == before


def test_failure_while_writing_the_second_mesh_rolls_back(scene, monkeypatch):
    """If writing the attributes of the second mesh fails, the first mesh's new attributes are removed again and
    its old ones, with the metadata, are untouched; no staging attribute is left anywhere."""
    ground, box = _baked_pair(scene)
    before = _state([ground, box])
    real_stage = bake_attributes._stage

    def failing_stage(mesh, domain, payloads):
        if mesh.name == box.data.name:
            raise MemoryError("out of memory while writing")
        return real_stage(mesh, domain, payloads)

    monkeypatch.setattr(bake_attributes, "_stage", failing_stage)
    with pytest.raises(MemoryError):
        bake([ground, box], rays=64)
    assert _state([ground, box]) == before
    for obj in (ground, box):
        assert not [a.name for a in obj.data.attributes if a.name.startswith(bake_attributes.STAGING_PREFIX)]


def test_rebake_with_fewer_bands_removes_the_stale_attributes(scene):
    """A successful re-bake replaces the add-on's attributes: after a 5-band bake, a 2-band bake leaves exactly
    SHPRT_T0, SHPRT_T1 and SHPRT_AO (no stale SHPRT_T2..T8 to be misread as current)."""
    ground = grid(scene, "ground", segments=4)
    bake([ground], bands=5, rays=16)
    assert len([a for a in ground.data.attributes if a.name.startswith("SHPRT_")]) == 10
    bake([ground], bands=2, rays=16)
    assert sorted(a.name for a in ground.data.attributes if a.name.startswith("SHPRT_")) == \
        ["SHPRT_AO", "SHPRT_T0", "SHPRT_T1"]
    assert transfer_of(ground.data, 2).shape == (25, 4)


def test_failed_bake_with_apply_modifiers_leaves_the_modifiers(scene):
    """apply_modifiers=True is a repair the user asked for on a bake that then fails (a faceless object in the
    group): the object must keep its Subdivision modifier and its own mesh, as if nothing had run."""
    smooth = grid(scene, "smooth", segments=3, size=1.0)
    smooth.modifiers.new("Subdivision", 'SUBSURF').levels = 1
    bad = mesh_object(scene, "bad", [(0, 0, 0), (1, 0, 0)], [], edges=[(0, 1)])
    bpy.context.view_layer.update()
    before = _state([smooth, bad])
    meshes = set(bpy.data.meshes.keys())
    with pytest.raises(BakeInputError, match="'bad'"):
        bake([smooth, bad], apply_modifiers=True)
    assert _state([smooth, bad]) == before
    assert set(bpy.data.meshes.keys()) == meshes, "no orphan mesh may be left behind"


def test_cancelled_bake_with_make_single_user_keeps_the_shared_mesh(scene):
    """make_single_user=True on a bake that is then cancelled must not have split the shared mesh: both objects
    still use the same mesh datablock, and no copy is left behind."""
    low = cube(scene, "low", size=1.0)
    high = bpy.data.objects.new("high", low.data)
    high.location = (0, 0, 3)
    scene.collection.objects.link(high)
    bpy.context.view_layer.update()
    meshes = set(bpy.data.meshes.keys())
    with pytest.raises(BakeCancelled):
        bake([low, high], make_single_user=True, should_cancel=lambda: True)
    assert low.data == high.data and low.data.users == 2
    assert set(bpy.data.meshes.keys()) == meshes

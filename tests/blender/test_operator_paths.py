"""The panel's operators on inputs a user produces that the other tests do not: each failure is one
line naming the object, file or setting, and leaves the previous bake as it was (bpy.ops in background
mode; the modal path's ending through the operator's own _end, since a background Blender has no window
to run a modal operator in)."""

import bpy
import pytest

from bake_scenes import grid, snapshot
from texel_scenes import uv_grid

from shprt_addon.blender.bake.bake_job import BakeJob
from shprt_addon.blender.bake.texel_bake import TexelBakeJob
from shprt_addon.blender.ui.operators import SHPRT_OT_bake

pytestmark = pytest.mark.blender

#: What numpy says when a texel map of the settings' largest size cannot be allocated.
NUMPY_OUT_OF_MEMORY = ("Unable to allocate 64.0 GiB for an array with shape (4294836225, 4) and data type "
                       "float32")


def _select(*objects):
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


def _out_of_memory(*args, **kwargs):
    raise MemoryError(NUMPY_OUT_OF_MEMORY)


@pytest.mark.parametrize("target", ['VERTICES', 'TEXELS'])
def test_a_bake_out_of_memory_is_one_line_naming_the_sizes_and_keeps_the_previous_bake(scene, monkeypatch,
                                                                                       target):
    """A bake whose arrays do not fit (a 65535 x 65535 texel map asks numpy for 64 GiB) is an error line
    naming the settings that size it, not a traceback; the mesh keeps its earlier vertex bake."""
    ground = uv_grid(scene, "ground", segments=4)
    _select(ground)
    scene.shprt.rays = 8
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    before = snapshot(ground.data)
    scene.shprt.bake_target = target
    scene.shprt.texel_width = scene.shprt.texel_height = 65535
    monkeypatch.setattr(TexelBakeJob if target == 'TEXELS' else BakeJob, "run", _out_of_memory)
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    message = str(raised.value).strip()
    assert "Traceback" not in message and len(message.splitlines()) == 1, message
    assert "not enough memory for the bake (Unable to allocate 64.0 GiB" in message
    assert ("65535 x 65535 texels: lower Width and Height" if target == 'TEXELS' else "lower Rays (8)") in message
    assert snapshot(ground.data) == before


def test_the_modal_bake_ending_out_of_memory_reports_one_line(scene):
    """The worker thread's MemoryError, handed to the modal operator's ending, is reported as the
    synchronous bake reports it (not an empty line: str(MemoryError()) is '')."""
    scene.shprt.bake_target = 'TEXELS'

    class Ending:
        error = MemoryError()
        discarded = False

        def __init__(self):
            self.reports = []

        def report(self, kind, text):
            self.reports.append((kind, text))

    class Job:
        def discard(self):
            Ending.discarded = True

    ending = Ending()
    assert SHPRT_OT_bake._end(ending, Job()) == {'CANCELLED'}
    assert Ending.discarded
    assert ending.reports == [({'ERROR'}, "not enough memory for the bake (out of memory); Bake Into Texels at "
                                          "1024 x 1024 texels: lower Width and Height; nothing was changed")]

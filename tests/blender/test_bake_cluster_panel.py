"""The panel's Cluster setting (scene.shprt.cluster): shprt.bake traces on Dask as ``bake --cluster`` does.

The plain panel bake of a ground under a box is the reference: with Cluster 'local:1' the operator must
write the same SHPRT_ attributes, byte for byte. The modal event loop cannot run headless, so the
cancel test runs the operator's prepared job (panel_bake_job, what invoke hands its worker thread) in
a thread with a should_cancel, as the modal operator does; Esc sets that flag. Every failure must leave
the meshes' previous attributes as they were. Loopback only.
"""

import socket
import sys
import threading

import bpy
import pytest

from bake_scenes import cube, grid, snapshot

from shprt_addon.blender.ui.operators import panel_bake_job
from shprt_addon.core.bake.transfer import BakeCancelled

pytestmark = pytest.mark.blender

#: Few rays: the identity does not depend on the count.
RAYS = 32


def _needs_distributed():
    pytest.importorskip("distributed", reason="the Cluster setting needs the optional 'distributed' package "
                                              "(requirements-cluster.txt)")


def _selected_scene(scene):
    """A ground under a box, both selected (the box shadows the ground), at RAYS rays."""
    ground = grid(scene, segments=6)
    box = cube(scene, size=0.5, location=(0, 0, 0.5))
    for obj in (ground, box):
        obj.select_set(True)
    bpy.context.view_layer.objects.active = ground
    scene.shprt.rays, scene.shprt.seed = RAYS, 3
    return [ground, box]


def _shprt_attributes(objects):
    """{object name: {SHPRT_ attribute name: (domain, type, bytes)}}."""
    return {o.name: {k: v for k, v in snapshot(o.data)["attributes"].items() if k.startswith("SHPRT_")}
            for o in objects}


def _free_port():
    """A loopback port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_cluster_local_1_equals_the_plain_panel_bake(scene):
    _needs_distributed()
    objects = _selected_scene(scene)
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    plain = _shprt_attributes(objects)
    assert all(plain.values())
    assert bpy.ops.shprt.clear() == {'FINISHED'}
    assert not any(_shprt_attributes(objects).values())
    scene.shprt.cluster = "local:1"
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert _shprt_attributes(objects) == plain
    assert objects[0].data["shprt"]["backend"] == "embree", "the worker traced with Embree"


@pytest.mark.slow
def test_should_cancel_mid_cluster_bake_cancels_and_leaves_the_previous_bake(scene):
    _needs_distributed()
    objects = _selected_scene(scene)
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    before = [snapshot(o.data) for o in objects]
    scene.shprt.rays = 2 * RAYS                        # the cluster bake would change every attribute
    scene.shprt.cluster = "local:1"
    job = panel_bake_job(bpy.context)
    seen, outcome = [], []

    def cancel_after_the_first_range():               # Esc pressed once some ranges have come back
        return bool(seen) and seen[-1][0] < seen[-1][1]

    def work():                                       # the modal operator's worker thread
        try:
            job.run(progress=lambda done, total: seen.append((done, total)),
                    should_cancel=cancel_after_the_first_range)
            outcome.append("finished")
        except BaseException as error:
            outcome.append(error)

    thread = threading.Thread(target=work)
    thread.start()
    thread.join(timeout=300)
    assert not thread.is_alive()
    assert isinstance(outcome[0], BakeCancelled), outcome
    assert seen and 0 < seen[-1][0] < seen[-1][1], "cancelled mid-bake, after some ranges were traced"
    job.discard()
    assert [snapshot(o.data) for o in objects] == before


@pytest.mark.slow
def test_an_unreachable_scheduler_is_one_line_naming_it_and_writes_nothing(scene):
    _needs_distributed()
    objects = _selected_scene(scene)
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    before = [snapshot(o.data) for o in objects]
    address = f"tcp://127.0.0.1:{_free_port()}"
    scene.shprt.cluster = address
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    message = str(raised.value).strip()
    assert len(message.splitlines()) == 1 and f"cannot use the Dask cluster {address}" in message, message
    assert [snapshot(o.data) for o in objects] == before


@pytest.mark.parametrize("setting, expected", [
    ("local:0", "Cluster local:0: local:N needs a whole number of workers N >= 1"),
    ("127.0.0.1:8786", "Cluster must be local:N, tcp://HOST:PORT or tls://HOST:PORT"),
])
def test_a_malformed_cluster_setting_is_refused_before_reading_the_scene(scene, setting, expected):
    objects = _selected_scene(scene)
    scene.shprt.cluster = setting
    with pytest.raises(RuntimeError, match=expected.replace(".", r"\.").replace("+", r"\+")):
        bpy.ops.shprt.bake()
    assert not any(_shprt_attributes(objects).values())


def test_cluster_with_bake_into_texels_is_refused_by_name(scene):
    objects = _selected_scene(scene)
    scene.shprt.cluster, scene.shprt.bake_target = "local:1", 'TEXELS'
    with pytest.raises(RuntimeError, match="Cluster 'local:1' traces vertex bakes only"):
        bpy.ops.shprt.bake()
    assert not any(_shprt_attributes(objects).values())


@pytest.mark.slow
def test_cluster_with_bounces_equals_the_plain_panel_bake(scene):
    """Bounces 2: the workers trace the gather's first pass, the panel's machine the rest; the RGB transfer
    and every other SHPRT_ attribute are the plain panel bake's bytes."""
    _needs_distributed()
    objects = _selected_scene(scene)
    scene.shprt.bounces = 2
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    plain = _shprt_attributes(objects)
    assert all("SHPRT_TR0" in attributes for attributes in plain.values())
    assert bpy.ops.shprt.clear() == {'FINISHED'}
    scene.shprt.cluster = "local:1"
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert _shprt_attributes(objects) == plain


def test_without_distributed_the_cluster_bake_is_one_line_and_writes_nothing(scene, monkeypatch):
    """As on a Blender whose Python lacks the optional package."""
    objects = _selected_scene(scene)
    monkeypatch.setitem(sys.modules, "distributed", None)
    scene.shprt.cluster = "local:1"
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.shprt.bake()
    message = str(raised.value).strip()
    assert len(message.splitlines()) == 1 and "Cluster needs Dask's 'distributed' package" in message, message
    assert not any(_shprt_attributes(objects).values())

"""The slow BVHTree back end: the same transfer as Embree, and a loud warning when it is used."""

import numpy as np
import pytest

import bpy

from shprt_addon.blender.bake import bake_job as bake_runner
from shprt_addon.blender.bake.bake_job import SLOW_BACKEND_WARNING, bake_objects
from shprt_addon.core.bake.transfer import TransferSettings

pytestmark = pytest.mark.blender

#: The back ends intersect differently at grazing edges, so a ray may flip; one ray
#: changes a coefficient by at most pi/rays * max|Y| = pi/64 * 0.55.
ONE_RAY = np.pi / 64 * 0.55


def read_transfer(mesh):
    values = np.empty(len(mesh.vertices) * 4, dtype=np.float32)
    mesh.color_attributes["SHPRT_T0"].data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3].copy()


def small_scene():
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=4.0)
    ground = bpy.context.object
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.6, location=(0.3, 0, 0.8), segments=12, ring_count=6)
    ball = bpy.context.object
    for polygon in ball.data.polygons:
        polygon.use_smooth = True
    return [ground, ball]


def test_bvhtree_back_end_matches_embree(scene):
    """Both back ends see the same rays; at most a handful of grazing rays differ per vertex."""
    objects = small_scene()
    settings = TransferSettings(rays=64)
    result = bake_objects(objects, bpy.context.evaluated_depsgraph_get(), settings, backend="embree")
    assert result.backend == "embree" and SLOW_BACKEND_WARNING not in result.notes
    embree = [read_transfer(o.data) for o in objects]
    result = bake_objects(objects, bpy.context.evaluated_depsgraph_get(), settings, backend="bvhtree")
    assert result.backend == "bvhtree" and SLOW_BACKEND_WARNING in result.notes
    for before, obj in zip(embree, objects):
        difference = np.abs(read_transfer(obj.data) - before)
        assert difference.max() <= 3 * ONE_RAY
        assert np.mean(difference > 1e-6) < 0.05


def test_missing_embreex_falls_back_with_a_warning(scene, monkeypatch):
    """Without embreex the bake still works, through BVHTree, and says so in its notes."""
    monkeypatch.setattr(bake_runner, "embree_available", lambda: False)
    result = bake_objects(small_scene(), bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=16))
    assert result.backend == "bvhtree"
    assert any("embreex is not available" in note for note in result.notes)
    with pytest.raises(ValueError, match="embree"):
        bake_objects(small_scene(), bpy.context.evaluated_depsgraph_get(), TransferSettings(rays=16),
                     backend="embree")

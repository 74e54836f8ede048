"""The shprt.project_world operator: what it stores on scene.shprt, and that it survives a save.

The light is stored as a FloatVectorProperty (float32): the stored values are the
float64 projection rounded to float32, exactly, and a save + reopen keeps those
float32 values bit for bit (docs/NOTES-blender.md).
"""

import bpy
import numpy as np
import pytest

import world_scenes as ws
from shprt_addon.blender.scene.light_store import stored_light
from shprt_addon.blender.ui.properties import LIGHT_ROWS
from shprt_addon.blender.scene.world_reader import project_hdri_file, project_world
from shprt_addon.core.sh.convolution import apply_window

pytestmark = pytest.mark.blender


def sky_world(scene, strength=1.5):
    pixels = ws.equirect_cap(32, 16, (0.8, -0.48, 0.36), 30.0, 4.0) + 0.1
    return ws.environment_world(scene, ws.float_image("sky", pixels), strength=strength)   # packed


def as_float32(values):
    return np.asarray(values, dtype=np.float64).astype(np.float32).astype(np.float64)


def raw_rows(scene):
    return np.array([tuple(row) for row in scene.shprt.light_coefficients], dtype=np.float64)


@pytest.mark.parametrize("bands", [3, 5])
def test_operator_stores_the_light_and_it_survives_save_and_reopen(scene, tmp_path, bands):
    sky_world(scene)
    scene.shprt.bands = bands
    expected = project_world(scene, bands).coefficients
    assert scene.shprt.light_bands == 0 and stored_light(scene) is None
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    assert scene.shprt.light_bands == bands
    stored = stored_light(scene)
    assert stored.shape == (bands * bands, 3)
    assert np.array_equal(stored, as_float32(expected))          # float32 storage, nothing else
    assert np.all(raw_rows(scene)[bands * bands:] == 0.0)         # the unused rows of LIGHT_ROWS
    assert "image 'sky'" in scene.shprt.light_origin

    path = str(tmp_path / "stored.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True)
    assert stored_light(bpy.context.scene) is None
    bpy.ops.wm.open_mainfile(filepath=path)
    reopened = bpy.context.scene
    assert reopened.shprt.light_bands == bands
    assert np.array_equal(stored_light(reopened), stored)
    assert raw_rows(reopened).shape == (LIGHT_ROWS, 3)


def test_operator_applies_the_window_setting(scene):
    """Stored = the projection times the Hanning factors per band (window width bands + 1)."""
    sky_world(scene)
    scene.shprt.window = 'HANNING'
    expected = apply_window(project_world(scene, 3).coefficients, "hanning")
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    assert np.array_equal(stored_light(scene), as_float32(expected))


def test_operator_projects_the_hdri_file_setting(scene, tmp_path):
    path = str(tmp_path / "file_sky.exr")
    ws.save_exr(ws.float_image("file sky", np.full((8, 16, 3), 0.75), pack=False), path, scene)
    scene.shprt.light_source = 'HDRI'
    scene.shprt.hdri_path = path
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    assert np.array_equal(stored_light(scene), as_float32(project_hdri_file(path, 3).coefficients))
    assert stored_light(scene)[0] == pytest.approx([0.75 * np.sqrt(4 * np.pi)] * 3, rel=1e-7)


def test_operator_on_a_bad_world_reports_and_keeps_the_stored_light(scene):
    sky_world(scene)
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    before = stored_light(scene).copy()
    scene.world.node_tree.links.clear()
    with pytest.raises(RuntimeError, match="nothing is connected to the World Output's Surface"):
        bpy.ops.shprt.project_world()
    assert np.array_equal(stored_light(scene), before)


def test_operator_with_an_empty_hdri_setting_names_it_and_keeps_the_stored_light(scene):
    """Light = HDRI File and no file chosen: one line naming the setting (it said "image file '' not found")."""
    sky_world(scene)
    assert bpy.ops.shprt.project_world() == {'FINISHED'}
    before = stored_light(scene).copy()
    scene.shprt.light_source = 'HDRI'
    with pytest.raises(RuntimeError, match="Light is HDRI File but the HDRI setting is empty"):
        bpy.ops.shprt.project_world()
    assert np.array_equal(stored_light(scene), before)

"""shprt.export_gltf from a script, and shprt's part in other people's glTF exports.

Operators run through bpy.ops in background mode, as a user's script would; exports of
scenes with no shprt data go through bpy.ops.export_scene.gltf with the add-on enabled
(gltf_files.gltf_hooks), as the File menu would.
"""

import bpy
import numpy as np
import pytest

from bake_scenes import bake, cube, uv_sphere
from gltf_files import Glb, export_gltf, shprt_helpers_left
from shprt_addon.core.codec.compression import CompressionSettings

pytestmark = pytest.mark.blender


def _baked_ball(scene, method="M2"):
    ball = uv_sphere(scene, "ball", location=(0, 0, 1))
    bake([ball], rays=16, compression=CompressionSettings(method))
    return ball


def test_export_gltf_operator_is_scriptable(scene, gltf_hooks, tmp_path, capfd):
    """bpy.ops.shprt.export_gltf(filepath=...) in background mode writes the file with the PRT data and
    no traceback; the options are properties (here: separate .gltf, selected only)."""
    plain = cube(scene, "plain", location=(3, 0, 0))       # before the bake: it casts shadows on the ball
    _baked_ball(scene)
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "out.glb")) == {'FINISHED'}
    glb = Glb(tmp_path / "out.glb")
    assert glb.shprt_extras("ball")["method"] == "M2" and "_SHPRT_Q0" in glb.primitive("ball")["attributes"]
    out = capfd.readouterr()
    assert "Traceback" not in out.out + out.err
    # The operator reports the error of the codes written (extras.shprt.errors), not the bake's.
    psnr = glb.shprt_extras("ball")["errors"]["coefficient_psnr"]
    assert f"shprt: mesh 'ball': 3 bands, M2, coefficient PSNR {psnr:.1f} dB as written" in out.out
    assert shprt_helpers_left() == []
    for obj in scene.objects:
        obj.select_set(obj is plain)
    assert bpy.ops.shprt.export_gltf(filepath=str(tmp_path / "sel.gltf"), export_format='GLTF_SEPARATE',
                                     use_selection=True) == {'FINISHED'}
    assert (tmp_path / "sel.gltf").is_file() and (tmp_path / "sel.bin").is_file()


@pytest.mark.parametrize("bad", ["missing folder", "no path", "a folder"])
def test_export_gltf_operator_refuses_bad_paths_in_one_line(scene, gltf_hooks, tmp_path, capfd, bad):
    """A path in a missing folder, an empty path or a folder: CANCELLED with a one-line error, no file."""
    _baked_ball(scene)
    path = {"missing folder": str(tmp_path / "nope" / "x.glb"), "no path": "", "a folder": str(tmp_path)}[bad]
    with pytest.raises(RuntimeError) as error:
        bpy.ops.shprt.export_gltf(filepath=path)
    message = str(error.value)
    assert "Traceback" not in message and len(message.strip().splitlines()) == 1, message
    assert list(tmp_path.iterdir()) == []
    assert shprt_helpers_left() == []


def test_plain_export_keeps_the_users_settings_and_says_nothing(scene, gltf_hooks, tmp_path, capfd):
    """With the add-on enabled, an export of a scene with no bake is Blender's own: 'Attributes' off stays off
    (a '_custom' attribute is not written), 'export all vertex colors' on stays on (a colour attribute not used
    by any material is written as COLOR_0), and nothing of shprt's is printed."""
    plain = cube(scene, "plain")
    custom = plain.data.attributes.new("_custom", 'FLOAT', 'POINT')
    custom.data.foreach_set("value", np.arange(len(plain.data.vertices), dtype=np.float32))
    plain.data.color_attributes.new("paint", 'FLOAT_COLOR', 'POINT')
    capfd.readouterr()
    export_gltf(tmp_path / "plain.glb", export_attributes=False, export_all_vertex_colors=True,
                export_vertex_color='ACTIVE')
    out = capfd.readouterr()
    attributes = Glb(tmp_path / "plain.glb").primitive("plain")["attributes"]
    assert "_CUSTOM" not in attributes and "COLOR_0" in attributes, sorted(attributes)
    assert "shprt" not in out.out + out.err


def test_a_baked_mesh_left_out_of_the_export_changes_nothing(scene, gltf_hooks, tmp_path, capfd):
    """A scene with a baked mesh, exported with 'selected only' and just an unbaked one selected: no shprt data,
    the user's settings stay (no '_custom' attribute with Attributes off), nothing of shprt's printed."""
    plain = cube(scene, "plain", location=(3, 0, 0))
    plain.data.attributes.new("_custom", 'FLOAT', 'POINT')
    ball = _baked_ball(scene)
    ball.select_set(False)
    plain.select_set(True)
    capfd.readouterr()
    export_gltf(tmp_path / "sel.glb", use_selection=True, export_attributes=False)
    out = capfd.readouterr()
    glb = Glb(tmp_path / "sel.glb")
    assert glb.mesh_names() == ["plain"] and "_CUSTOM" not in glb.primitive("plain")["attributes"]
    assert glb.scene_light() is None
    assert "shprt" not in out.out + out.err

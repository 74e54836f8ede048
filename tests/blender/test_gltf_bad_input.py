"""glTF export around the edges: unbaked and stale meshes, AO colour, vertex colours, failures, the user's scene.

Most exports here run in this process through bpy.ops.export_scene.gltf with the
add-on enabled (gltf_files.gltf_hooks), as a user's script or the File menu would;
the --no-ao-colour and bad-path cases go through ``python -m shprt_addon bake --gltf``.
"""

import math
import os

import bpy
import numpy as np
import pytest

from bake_scenes import bake, cube, run_cli, save_blend, snapshot, uv_sphere
from gltf_files import HDRI, Glb, export_gltf, shprt_helpers_left, validate
from shprt_addon.core.codec.compression import CompressionSettings

pytestmark = pytest.mark.blender

#: COLOR_0 is the AO written as float32 (the helper is a float attribute): T0 / (sqrt(pi) / 2)
#: from the float32 glb transfer, both float32 roundings of values <= 1.01.
AO_ATOL = 2.5e-7
#: An unoccluded point's T0 = pi Y00 = sqrt(pi) / 2, which the AO colour divides by (a closed form,
#: not the exporter's constant, so a wrong normaliser in the exporter fails here).
PI_Y00 = math.sqrt(math.pi) / 2
STALE_WARNING = "shprt: mesh 'ball' exported without PRT data"


def _baked_pair(scene, method="M2"):
    """A smooth sphere over a flat cube, baked together with ``method``."""
    ball = uv_sphere(scene, "ball", location=(0, 0, 1))
    box = cube(scene, "box")
    bake([ball, box], rays=16, compression=CompressionSettings(method))
    return ball, box


def _snapshots():
    return {mesh.name: snapshot(mesh) for mesh in bpy.data.meshes}


def _shprt_named(mesh):
    """{name: (domain, type, float32 bytes)} of a mesh's _SHPRT_* attributes (imported: float VEC3)."""
    out = {}
    for attribute in mesh.attributes:
        if attribute.name.startswith("_SHPRT_"):
            buf = np.empty(len(attribute.data) * 3, np.float32)
            attribute.data.foreach_get("vector", buf)
            out[attribute.name] = (attribute.domain, attribute.data_type, buf.tobytes())
    return out


def test_unbaked_objects_export_without_shprt_data(scene, gltf_hooks, validator, tmp_path, capfd):
    """A file with no baked mesh exports as Blender would export it: no _SHPRT_* attribute, no extras.shprt,
    no scene light, no shprt warning, valid; a baked mesh beside an unbaked one leaves the unbaked one alone."""
    cube(scene, "plain")
    export_gltf(tmp_path / "plain.glb")
    glb = Glb(tmp_path / "plain.glb")
    attributes = glb.primitive("plain")["attributes"]
    assert not [a for a in attributes if a.startswith("_SHPRT")] and "COLOR_0" not in attributes
    assert glb.shprt_extras("plain") is None and glb.scene_light() is None
    assert "shprt:" not in capfd.readouterr().out
    ball, _ = _baked_pair(scene)
    export_gltf(tmp_path / "mixed.glb")
    mixed = Glb(tmp_path / "mixed.glb")
    assert not [a for a in mixed.primitive("plain")["attributes"] if a.startswith("_SHPRT")]
    assert mixed.shprt_extras("plain") is None and mixed.shprt_extras("ball")["method"] == "M2"
    report = validate(validator, [tmp_path / "plain.glb", tmp_path / "mixed.glb"], str(tmp_path))
    assert [r["numErrors"] for r in report.values()] == [0, 0], report


@pytest.mark.parametrize("change", ["edit a vertex", "move the object"])
def test_stale_bake_exports_without_prt_data_and_warns(scene, gltf_hooks, tmp_path, capfd, change):
    """A mesh edited (or moved) after its bake exports with no _SHPRT_* data and no extras.shprt; the exporter's
    log prints a warning naming it, and the export operator reports it (a Blender report: the Info editor in
    the UI, 'Warning: ...' on stdout in background mode). The box baked with it goes stale too (the ball's
    shadow on it changed), while a cube baked on its own, far away and with its group's occluders only,
    keeps its data."""
    ball, _ = _baked_pair(scene)
    lone = cube(scene, "lone", location=(40, 0, 0))
    bake([lone], rays=16, compression=CompressionSettings("M2"), occluder_scope="group")
    if change == "edit a vertex":
        ball.data.vertices[0].co.z += 0.05
    else:
        ball.location.x += 0.5
    capfd.readouterr()
    export_gltf(tmp_path / "stale.glb")
    out = capfd.readouterr()
    glb = Glb(tmp_path / "stale.glb")
    for name in ("ball", "box"):
        assert not [a for a in glb.primitive(name)["attributes"] if a.startswith("_SHPRT")], name
        assert glb.shprt_extras(name) is None
    assert glb.shprt_extras("lone")["method"] == "M2" and "_SHPRT_Q0" in glb.primitive("lone")["attributes"]
    text = out.out + out.err
    assert f"WARNING: {STALE_WARNING}" in text, text[-3000:]               # the exporter's log
    assert f"Warning: {STALE_WARNING}" in text, text[-3000:]               # the operator's report
    assert "shprt: mesh 'box' exported without PRT data: something that casts shadows on it changed" in text


def test_stale_mesh_in_a_partial_cli_bake_warns(scene, tmp_path):
    """``bake --objects box --gltf`` of a file whose ball was baked before and then edited: the ball exports
    without PRT data and the command's output carries the warning."""
    ball, _ = _baked_pair(scene)
    ball.data.vertices[0].co.z += 0.05
    blend = save_blend(tmp_path / "edited.blend")
    result = run_cli("bake", blend, "--objects", "box", "--rays", 8, "--method", "M2", "--gltf", tmp_path / "out.glb")
    assert result.returncode == 0, result
    assert STALE_WARNING in result.stdout + result.stderr
    glb = Glb(tmp_path / "out.glb")
    assert glb.shprt_extras("ball") is None and glb.shprt_extras("box")["method"] == "M2"


def test_ao_colour_by_default_and_not_with_no_ao_colour(exports, tmp_path):
    """The CLI writes COLOR_0 = (AO, AO, AO, 1) with AO = T0 / 0.886227 clamped to [0, 1] on every baked mesh;
    with --no-ao-colour there is no COLOR_0 (and the PRT data is unchanged)."""
    glb = Glb(exports["M2"]["glb"])
    for name in glb.mesh_names():
        colour = glb.attribute(name, "COLOR_0")
        t0 = glb.attribute(name, "_SHPRT_T0")[:, 0].astype(np.float64)
        assert colour.shape[1] == 4 and np.all(colour[:, 3] == 1.0)
        expected = np.clip(t0 / PI_Y00, 0.0, 1.0)
        assert np.allclose(colour[:, :3], expected[:, None], rtol=0, atol=AO_ATOL), name
    out = tmp_path / "no_ao.glb"
    result = run_cli("bake", exports["M2"]["blend"], "--method", "M2", "--rays", 32, "--hdri", HDRI,
                     "--no-ao-colour", "--gltf", out)
    assert result.returncode == 0, result
    no_ao = Glb(out)
    for name in no_ao.mesh_names():
        attributes = no_ao.primitive(name)["attributes"]
        assert "COLOR_0" not in attributes and "_SHPRT_Q0" in attributes, (name, sorted(attributes))
        assert np.array_equal(no_ao.attribute(name, "_SHPRT_T0"), glb.attribute(name, "_SHPRT_T0"))


def test_export_all_vertex_colors_does_not_duplicate_shprt_attributes(scene, gltf_hooks, tmp_path, capfd):
    """With 'export all vertex colors' on (the exporter's default, here asked for explicitly) the SHPRT_* colour
    attributes are not written again as clamped COLOR_n: COLOR_0 (the AO) is the only colour; the hook says so."""
    _baked_pair(scene)
    export_gltf(tmp_path / "all_colours.glb", export_all_vertex_colors=True)
    glb = Glb(tmp_path / "all_colours.glb")
    for name in ("ball", "box"):
        colours = sorted(a for a in glb.primitive(name)["attributes"] if a.startswith("COLOR_"))
        assert colours == ["COLOR_0"], (name, colours)
    assert "'export all vertex colors' is off for this export" in capfd.readouterr().out


def test_export_leaves_the_scene_as_it_was(scene, gltf_hooks, tmp_path):
    """Every mesh's attributes (bytes), metadata and active colours are the same after an export, and
    no _SHPRT_* helper is left on any mesh."""
    _baked_pair(scene)
    cube(scene, "plain", location=(3, 0, 0))
    before = _snapshots()
    export_gltf(tmp_path / "ok.glb")
    assert shprt_helpers_left() == []
    assert _snapshots() == before


def test_failed_export_leaves_no_helpers(scene, gltf_hooks, tmp_path):
    """An export that fails when it writes the file (the path is a folder) raises, and leaves no _SHPRT_* helper
    on any mesh right away (a background script gets no timer to clean up later), scene unchanged."""
    _baked_pair(scene)
    before = _snapshots()
    folder = tmp_path / "taken.glb"
    folder.mkdir()
    with pytest.raises(RuntimeError, match="Is a directory"):
        export_gltf(folder)
    assert shprt_helpers_left() == []
    assert _snapshots() == before


def test_cli_export_failure_is_one_line_and_leaves_no_helpers(scene, gltf_hooks, tmp_path):
    """cli.export_gltf (the --gltf step) to a file name the system refuses (too long): the exporter itself
    fails, the CommandError is one line naming the cause, and no helper is left."""
    from shprt_addon.cli import CommandError
    from shprt_addon.cli import export_gltf as cli_export_gltf
    _baked_pair(scene)
    before = _snapshots()
    with pytest.raises(CommandError) as failure:
        cli_export_gltf(str(tmp_path / ("x" * 300 + ".glb")))
    message = str(failure.value)
    assert "\n" not in message and "File name too long" in message, message
    assert shprt_helpers_left() == [] and _snapshots() == before


@pytest.mark.parametrize("kind", ["the path is a folder", "its parent is a file"])
def test_cli_gltf_to_a_bad_path_is_one_line_error(scene, tmp_path, kind):
    """``bake --gltf`` to a path that cannot be written exits with status 2 and one 'shprt: error:' line
    naming the path (docs/INTERFACE.md), not a traceback."""
    cube(scene, "box")
    blend = save_blend(tmp_path / "box.blend")
    if kind == "the path is a folder":
        target = tmp_path / "taken.glb"
        target.mkdir()
    else:
        (tmp_path / "a_file").write_text("")
        target = tmp_path / "a_file" / "out.glb"
    result = run_cli("bake", blend, "--rays", 4, "--gltf", target)
    assert result.returncode == 2, result
    assert len(result.errors) == 1 and str(target) in result.errors[0], result
    assert "Traceback" not in result.errors[0]
    error_lines = [line for line in result.stderr.splitlines() if "shprt: error" in line]
    assert error_lines == result.errors


def test_reexport_keeps_a_users_own_shprt_named_attributes(scene, gltf_hooks, exports, tmp_path, monkeypatch):
    """Attributes named _SHPRT_* that shprt did not put there (a shprt glb imported into Blender by its own
    importer, without shprt's import hook) are the user's: an export neither deletes them from the scene nor
    hands their mesh another mesh's extras (the imported 'ball.001' beside the baked 'ball')."""
    import shprt_addon
    module_getattr = shprt_addon.__getattr__

    def without_import_hook(name):
        if name == "glTF2ImportUserExtension":
            raise AttributeError(name)
        return module_getattr(name)
    bpy.ops.wm.open_mainfile(filepath=exports["M2"]["blend"], load_ui=False)
    monkeypatch.setattr(shprt_addon, "__getattr__", without_import_hook)
    bpy.ops.import_scene.gltf(filepath=exports["float"]["glb"])
    monkeypatch.undo()
    imported = bpy.data.meshes["ball.001"]
    for obj in bpy.context.selected_objects:        # the import, over the baked objects: keep them out of
        obj.hide_render = True                      # the renders, so that they cast no shadow on the bake
    own = sorted(a.name for a in imported.attributes if a.name.startswith("_SHPRT_"))
    assert own == ["_SHPRT_T0", "_SHPRT_T1", "_SHPRT_T2"]
    before = _shprt_named(imported)
    export_gltf(tmp_path / "reexport.glb")
    assert _shprt_named(imported) == before
    assert [name for name, _ in shprt_helpers_left()] == ["ball.001"] * 3 + ["box.001"] * 3 + ["ground.001"] * 3
    glb = Glb(tmp_path / "reexport.glb")
    assert glb.shprt_extras("ball")["method"] == "M2"
    extras = glb.shprt_extras("ball.001")
    assert extras is None or extras["method"] == "float", extras        # its own imported extras at most
    assert "_SHPRT_Q0" not in glb.primitive("ball.001")["attributes"]
    assert os.path.getsize(tmp_path / "reexport.glb") > 0

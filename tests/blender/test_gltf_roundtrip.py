"""Export -> import -> export: a shprt file read back into Blender with the add-on gives the same data again.

The import goes through bpy.ops.import_scene.gltf with the add-on enabled (its import hook,
shprt_addon/blender/export/gltf_import.py), the second export through bpy.ops.export_scene.gltf,
as a user's File menu would. The first file of each method is the CLI's (gltf_files.exports).
Blender's importer without the add-on fails on every quantized file (test_gltf_import.py).
"""

import bpy
import numpy as np
import pytest

from gltf_files import METHODS, SCENE_OBJECTS, Glb, blender_elements, export_gltf, match_elements
from shprt_addon.blender.export.gltf_import import BLENDER_TO_GLTF

pytestmark = pytest.mark.blender

#: Blender keeps an imported mesh's custom normals as two 16-bit integers per corner
#: (the custom_normal INT16_2D attribute), so a smooth mesh's normals come back within
#: about 1e-4 (seen: 1.0e-4 on the sphere); positions and every shprt number are exact.
NORMAL_ROUND_TRIP = 2e-4
#: The transfer turned into glTF's frame at export and back at import: two float32
#: roundings and two SH rotations (fitted to float64 precision) of values |T| < 2.1.
TRANSFER_ROUND_TRIP = 1e-6


def _import(path):
    result = bpy.ops.import_scene.gltf(filepath=str(path))
    assert result == {'FINISHED'}, result


@pytest.mark.parametrize("method", METHODS)
def test_export_import_export_gives_the_same_bytes(scene, gltf_hooks, exports, tmp_path, method):
    """Every mesh's extras.shprt, the scene's shprt_light and the bytes of every vertex attribute
    (_SHPRT_T*, _SHPRT_Q*, COLOR_0 (the AO), POSITION) are the first file's; NORMAL within NORMAL_ROUND_TRIP."""
    original = Glb(exports[method]["glb"])
    _import(exports[method]["glb"])
    export_gltf(tmp_path / "again.glb")
    again = Glb(tmp_path / "again.glb")
    assert sorted(again.mesh_names()) == sorted(original.mesh_names())
    assert again.json["scenes"][0]["extras"]["shprt_light"] == original.json["scenes"][0]["extras"]["shprt_light"]
    for name in SCENE_OBJECTS:
        assert again.shprt_extras(name) == original.shprt_extras(name), name
        first, second = original.primitive(name)["attributes"], again.primitive(name)["attributes"]
        assert sorted(first) == sorted(second), (name, sorted(first), sorted(second))
        assert any(a.startswith("_SHPRT_Q") for a in first) == (method != "float")
        for attribute in sorted(first):
            if attribute == "NORMAL":
                np.testing.assert_allclose(again.attribute(name, attribute), original.attribute(name, attribute),
                                           atol=NORMAL_ROUND_TRIP)
                continue
            assert again.attribute(name, attribute).tobytes() == original.attribute(name, attribute).tobytes(), \
                (name, attribute)


@pytest.mark.parametrize("method", ["float", "M3", "auto"])
def test_import_gives_the_bake_back_in_blenders_frame(scene, gltf_hooks, exports, sides, method):
    """After the import each mesh holds SHPRT_T* in Blender's frame equal (to float32 round trips) to the
    baked .blend's at every vertex, SHPRT_AO, bake metadata with its bands and, for a quantized method,
    the method and packed codes re-encoded in Blender's frame (SHPRT_Q*, SHPRT_D*); the scene has the light."""
    from shprt_addon.blender.scene.attributes import read_transfer
    from shprt_addon.blender.scene.light_store import stored_light
    from shprt_addon.blender.scene.staleness import stale_reason
    from test_panel_draw import draw as panel_draw
    _import(exports[method]["glb"])
    np.testing.assert_allclose(stored_light(bpy.context.scene), sides[method]["light"], rtol=1e-6, atol=1e-6)
    for name in SCENE_OBJECTS:
        obj = bpy.data.objects[name]
        mesh = obj.data
        metadata = mesh["shprt"].to_dict()
        assert metadata["bands"] == 3 and "SHPRT_AO" in mesh.attributes
        assert stale_reason(obj, metadata, bpy.context.evaluated_depsgraph_get()) == ""
        imported = blender_elements(obj)
        gltf_positions = imported["positions"] @ BLENDER_TO_GLTF.T
        gltf_normals = imported["normals"] @ BLENDER_TO_GLTF.T
        match = match_elements(gltf_positions, gltf_normals, sides[method]["objects"][name])
        expected = sides[method]["objects"][name]["transfer"][match]
        np.testing.assert_allclose(read_transfer(mesh, 3), expected, atol=TRANSFER_ROUND_TRIP)
        assert metadata["imported_from"] == f"{method}.glb"
        bpy.context.view_layer.objects.active = obj
        labels = panel_draw(bpy.context).labels
        assert any(text.startswith(f"Imported from {method}.glb") for text in labels), labels
        if method == "float":
            assert "codec" not in metadata and "SHPRT_Q0" not in mesh.attributes
        else:
            assert metadata["codec"]["method"] == ("auto48" if method == "auto" else method)
            assert "SHPRT_Q0" in mesh.attributes and "SHPRT_D0" in mesh.attributes


def test_merge_vertices_import_keeps_the_data(scene, gltf_hooks, exports, tmp_path):
    """With 'Merge Vertices' asked for, a shprt mesh is still imported one glTF vertex per Blender vertex
    (so each keeps its data) and exports again with the same codes."""
    original = Glb(exports["M2"]["glb"])
    assert bpy.ops.import_scene.gltf(filepath=exports["M2"]["glb"], merge_vertices=True) == {'FINISHED'}
    assert all("SHPRT_Q0" in bpy.data.objects[name].data.attributes for name in SCENE_OBJECTS)
    export_gltf(tmp_path / "again.glb")
    again = Glb(tmp_path / "again.glb")
    for name in SCENE_OBJECTS:
        assert again.attribute(name, "_SHPRT_Q0").tobytes() == original.attribute(name, "_SHPRT_Q0").tobytes()


def test_a_plain_gltf_imports_as_blender_imports_it(scene, gltf_hooks, tmp_path):
    """A file with no shprt data: the import hook adds nothing (no SHPRT_* attribute, no stored light)."""
    from bake_scenes import cube
    plain = cube(scene, "plain")
    plain.data.attributes.new("_custom", 'FLOAT', 'POINT')
    export_gltf(tmp_path / "plain.glb")
    bpy.ops.wm.read_homefile(use_empty=True)
    _import(tmp_path / "plain.glb")
    mesh = bpy.data.objects["plain"].data
    assert not [a.name for a in mesh.attributes if a.name.startswith("SHPRT_")]
    assert "_CUSTOM" in mesh.attributes and "shprt" not in mesh          # the exporter upper-cases names
    assert bpy.context.scene.shprt.light_bands == 0

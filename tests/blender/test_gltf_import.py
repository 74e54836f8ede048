"""A round trip through Blender's own glTF importer keeps the _SHPRT_* attributes and their values.

This is what a user who imports a shprt file back into Blender gets. Blender 5.0's
importer (io_scene_gltf2 5.0.21) has two defects that break it, both outside shprt
(blender/imp/mesh.py; read, and seen here):

- IMPORTER_SET_ORDER: custom attribute names are kept in a set, but the list of
  arrays their data is appended to is started in the primitive's order, with each
  attribute's width. Where the set's order (Python's per-process string hashing)
  puts a VEC4 attribute on a VEC3 one's slot, the import fails ("all the input array
  dimensions ... must match"): every quantized file mixes VEC3 (_SHPRT_T) and VEC4
  (_SHPRT_Q). A float file (VEC3 only) imports whatever the order.
- IMPORTER_U8_AS_COLOUR: an UNSIGNED_BYTE VEC4 attribute becomes a BYTE_COLOR, whose
  values are colours in [0, 1]: the code bytes 0..255 do not survive.

The test checks the round trip in full and, where it fails, says which of these it
saw (xfail); any other difference fails. For a quantized file, which one shows
depends on the process's hash seed, not on shprt.
"""

import bpy
import numpy as np
import pytest

from gltf_files import SCENE_OBJECTS, Glb, gltf_to_blender

pytestmark = pytest.mark.blender

IMPORTER_SET_ORDER = ("Blender's glTF importer starts its custom-attribute arrays in the primitive's order but "
                      "fills them in a set's order, so VEC3 and VEC4 attributes collide "
                      "(io_scene_gltf2 5.0.21, blender/imp/mesh.py)")
IMPORTER_U8_AS_COLOUR = "Blender's glTF importer turns UNSIGNED_BYTE VEC4 attributes into BYTE_COLOR (0..1 colours)"
#: Imported positions are the glb's float32 values with the axes swapped back (exact).
POSITION_MATCH = 1e-6


def _attribute_values(attribute):
    width = {'FLOAT_VECTOR': 3, 'FLOAT_COLOR': 4, 'BYTE_COLOR': 4, 'INT': 1, 'FLOAT': 1}[attribute.data_type]
    field = {'FLOAT_VECTOR': "vector", 'FLOAT_COLOR': "color", 'BYTE_COLOR': "color"}.get(attribute.data_type, "value")
    values = np.empty(len(attribute.data) * width, np.float32)
    attribute.data.foreach_get(field, values)
    return values.reshape(len(attribute.data), width)


def _candidates(imported_positions, glb_positions):
    """For each imported vertex, the glb vertices at its position (split copies share one)."""
    p = gltf_to_blender(glb_positions)
    return [np.flatnonzero(np.linalg.norm(p - q, axis=1) < POSITION_MATCH) for q in imported_positions]


def _matches(values, glb_values, candidates):
    return all(any(np.array_equal(values[i], glb_values[c]) for c in near) for i, near in enumerate(candidates))


@pytest.mark.parametrize("method", ["float", "M2"])
def test_import_keeps_shprt_attributes(scene, exports, method):
    """After bpy.ops.import_scene.gltf every mesh has _SHPRT_T0..T2 as float vectors equal to the file's
    values at every vertex and, for a quantized method, _SHPRT_Q0.. equal to its code bytes."""
    glb = Glb(exports[method]["glb"])
    try:
        bpy.ops.import_scene.gltf(filepath=exports[method]["glb"])
    except RuntimeError as error:
        if "all the input array dimensions" in str(error):
            pytest.xfail(f"{IMPORTER_SET_ORDER}: the import failed")
        raise
    seen = set()
    for name in SCENE_OBJECTS:
        mesh = bpy.data.objects[name].data
        expected = sorted(a for a in glb.primitive(name)["attributes"] if a.startswith("_SHPRT_"))
        assert sorted(a.name for a in mesh.attributes if a.name.startswith("_SHPRT_")) == expected
        co = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("co", co)
        candidates = _candidates(co.reshape(-1, 3).astype(np.float64), glb.attribute(name, "POSITION"))
        assert all(c.size for c in candidates), f"{name}: an imported vertex is at no glb position"
        for attribute_name in expected:
            attribute = mesh.attributes[attribute_name]
            values = _attribute_values(attribute)
            if attribute_name.startswith("_SHPRT_Q"):
                if attribute.data_type == 'BYTE_COLOR':
                    codes = glb.attribute(name, attribute_name)
                    assert values.max() <= 1.0 < codes.max(), "a BYTE_COLOR that kept the bytes?"
                    seen.add(IMPORTER_U8_AS_COLOUR)
                    continue
                glb_values = glb.attribute(name, attribute_name).astype(np.float32)
            else:
                glb_values = glb.attribute(name, attribute_name)
            assert _matches(values, glb_values, candidates), f"{name}.{attribute_name}: imported values differ"
    if seen:
        pytest.xfail("; ".join(sorted(seen)))

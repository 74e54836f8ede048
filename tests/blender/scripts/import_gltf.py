"""Subprocess body of test_gltf_import.py: import a .glb with Blender's own glTF importer, in a process
whose string hashing the test fixes (PYTHONHASHSEED), and keep what came in.

Blender 5.0's importer (io_scene_gltf2, blender/imp/mesh.py) starts its list of custom-attribute
arrays in each primitive's attribute order, with each attribute's width, but later walks a set of
the names (Python's per-process string hashing orders it) and appends each attribute's data to
the array at the set's position. Its outcome therefore depends on the hash seed; this script
predicts, per mesh, whether the two orders put an attribute on an array of another width, by
doing the same set operations on the same names in this same process.

Writes OUT.npz (per mesh: the imported positions and every _SHPRT_* attribute's values) and prints
one line ``RESULT {json}``: the import error (or null), the prediction, the set order and the
imported attributes' data types. It exits 0 whatever the importer did. With ``--predict`` in place
of OUT.npz it only predicts (no bpy, a fraction of a second), so the test can look for hash seeds.
Usage: python import_gltf.py REPO GLB (OUT.npz | --predict)
"""

import json
import os
import sys

repo, glb_path, out_path = sys.argv[1:4]
sys.path[:0] = [repo, os.path.join(repo, "tests", "blender")]

import numpy as np  # noqa: E402

from gltf_files import TYPE_WIDTHS, Glb  # noqa: E402

WIDTHS = {'FLOAT_VECTOR': 3, 'FLOAT_COLOR': 4, 'BYTE_COLOR': 4, 'INT': 1, 'FLOAT': 1}


def importer_slots(glb, mesh):
    """(set order of the custom attributes, width of the array each set position is given), as the
    importer builds them: arrays appended in first-seen primitive order, names gathered in a set."""
    names, slot_widths = set({}), []
    for primitive in mesh["primitives"]:
        custom = [k for k in primitive["attributes"] if k.startswith('_')]
        for name in custom:
            if name not in names:
                slot_widths.append(TYPE_WIDTHS[glb.accessor_info(primitive["attributes"][name])["type"]])
        names.update(set(custom))
    return list(names), slot_widths


def attribute_values(attribute):
    width = WIDTHS[attribute.data_type]
    field = {'FLOAT_VECTOR': "vector", 'FLOAT_COLOR': "color", 'BYTE_COLOR': "color"}.get(attribute.data_type, "value")
    values = np.empty(len(attribute.data) * width, np.float32)
    attribute.data.foreach_get(field, values)
    return values.reshape(len(attribute.data), width)


glb = Glb(glb_path)
prediction, set_orders = {}, {}
for mesh in glb.json["meshes"]:
    order, slot_widths = importer_slots(glb, mesh)
    widths = {name: TYPE_WIDTHS[glb.accessor_info(mesh["primitives"][0]["attributes"][name])["type"]]
              for name in order}
    set_orders[mesh["name"]] = order
    prediction[mesh["name"]] = any(widths[name] != slot_widths[i] for i, name in enumerate(order))

if out_path == "--predict":
    print("\nRESULT " + json.dumps({"collision_predicted": prediction, "set_order": set_orders}), flush=True)
    sys.exit(0)

import bpy  # noqa: E402  (only now: a prediction needs no Blender)

bpy.ops.wm.read_homefile(use_empty=True)
error = None
try:
    bpy.ops.import_scene.gltf(filepath=glb_path)
except RuntimeError as failure:
    error = str(failure)

arrays, data_types = {}, {}
if error is None:
    for mesh in glb.json["meshes"]:
        data = bpy.data.objects[mesh["name"]].data
        co = np.empty(len(data.vertices) * 3, np.float32)
        data.vertices.foreach_get("co", co)
        arrays[f"{mesh['name']}/position"] = co.reshape(-1, 3)
        data_types[mesh["name"]] = {}
        for attribute in data.attributes:
            if attribute.name.startswith("_SHPRT_"):
                data_types[mesh["name"]][attribute.name] = attribute.data_type
                arrays[f"{mesh['name']}/{attribute.name}"] = attribute_values(attribute)
np.savez(out_path, **arrays)
sys.stdout.flush()
print("\nRESULT " + json.dumps({"error": error, "collision_predicted": prediction, "set_order": set_orders,
                              "data_types": data_types, "hash_seed": os.environ.get("PYTHONHASHSEED")}), flush=True)

"""An independent decoder reads shprt's glb files: layout, codes and decoded values of every method.

The reader and decoder are gltf_files.py's own (its docstring says what they do
not use). Each glb vertex is matched to the Blender element it came from by
position (and normal, for CORNER-domain meshes), because Blender's exporter
splits and reorders vertices (docs/NOTES-blender.md).

What "the codes are right" means: the exporter re-encodes in glTF's frame, so the
expected codes are shprt's own encoding, with a codec rebuilt from the file's
extras alone, of the .blend's SHPRT_T* turned into glTF's frame
(gltf_export.gltf_frame_transfer). They must agree exactly, field by field and
byte by byte.
"""

import os

import numpy as np
import pytest

from gltf_files import (METHOD_BYTES, METHODS, SCENE_OBJECTS, Glb, codec_from_extras, decode_arithmetic,
                        decode_by_levels, error_bounds, glb_mesh_data, half_max_level_gap, match_elements,
                        unpack_fields_msb_first)
from shprt_addon.blender.export.gltf_export import gltf_frame_transfer

pytestmark = pytest.mark.blender

QUANTIZED = [m for m in METHODS if m != "float"]

#: The automatic method's budget when the CLI's --budget is left at its default.
AUTO_BITS = 48

#: The decoded levels are float64 and the values they are compared with are the
#: float64 values the exporter encoded: the bound holds up to rounding in the
#: level arithmetic (bias + step * i), far below this.
BOUND_SLACK_FLOAT64 = 1e-12
#: Against the glb's _SHPRT_T (float32 roundings of the same values): half an ulp
#: of the largest coefficient, |T| < 2.1 here, is 1.3e-7.
BOUND_SLACK_FLOAT32 = 2.5e-7
#: Arithmetic decoding bias + scale * p against the table: the tables are built by
#: the same formula, except mid-rise's last level, set to the range's end exactly
#: (a difference of a few float64 ulps).
ARITHMETIC_ATOL = 1e-12


def format_doc_worked_example():
    """{method: {'bytes', 'fields', 'p': [str]}} of docs/FORMAT.md's worked example, in the document's order."""
    import re

    from gltf_files import REPO
    with open(os.path.join(REPO, "docs", "FORMAT.md")) as f:
        text = f.read()
    example = text[text.index("### Worked example: one vertex, every method"):]
    out = {}
    for method, body in re.findall(r"\n\*\*(M1|M2|M3|M4|auto)\*\* (.*?)(?=\n\*\*|\n### )", example, re.S):
        out[method] = {line.split()[0]: line.split()[1:] for line in body.splitlines()
                       if line.startswith("    ") and line.split()[0] in ("bytes", "fields", "p")}
    return out


def format_doc_field_widths(method):
    """The field widths of ``method`` as docs/FORMAT.md's worked example writes them (its bit strings)."""
    return [len(field) for field in format_doc_worked_example()[method]["fields"]]


def _meshes(exports, sides, method):
    """[(name, glb data, Blender elements, match)] for the three objects of one method's file."""
    glb = Glb(exports[method]["glb"])
    out = []
    for name in SCENE_OBJECTS:
        data = glb_mesh_data(glb, name)
        elements = sides[method]["objects"][name]
        out.append((name, data, elements, match_elements(data["positions"], data["normals"], elements)))
    return out


@pytest.mark.parametrize("method", METHODS)
def test_attributes_and_extras_layout(exports, method):
    """Every mesh has _SHPRT_T0..T2 FLOAT VEC3 and, for a quantized method, exactly the _SHPRT_Q
    attributes its bytes need (UNSIGNED_BYTE VEC4, not normalised); extras.shprt has format 1, bands 3,
    the method, frame 'gltf', the field widths of docs/FORMAT.md's worked example, 2^bits levels each, scale and bias; trailing code
    bytes are 0; the scene's extras carry a 9 x 3 light."""
    glb = Glb(exports[method]["glb"])
    assert sorted(glb.mesh_names()) == sorted(SCENE_OBJECTS)
    for name in SCENE_OBJECTS:
        attributes = glb.primitive(name)["attributes"]
        for j in range(3):
            info = glb.accessor_info(attributes[f"_SHPRT_T{j}"])
            assert (info["componentType"], info["type"]) == (5126, "VEC3"), (name, j, info)
        extras = glb.shprt_extras(name)
        assert {k: extras[k] for k in ("format", "bands", "frame")} == {"format": 1, "bands": 3, "frame": "gltf"}
        q_names = sorted(a for a in attributes if a.startswith("_SHPRT_Q"))
        if method == "float":
            assert extras["method"] == "float" and q_names == [], (name, extras, q_names)
            continue
        assert extras["method"] == (method if method != "auto" else f"auto{AUTO_BITS}")
        if method != "auto":
            assert extras["bits"] == format_doc_field_widths(method)
        else:
            # The allocation may spend less than its budget (an exact table needs no more bits).
            assert len(extras["bits"]) == 9 and sum(extras["bits"]) <= AUTO_BITS, extras["bits"]
        byte_count = -(-sum(extras["bits"]) // 8)
        assert byte_count == extras["bytes_per_vertex"] and byte_count <= METHOD_BYTES[method]
        assert q_names == [f"_SHPRT_Q{j}" for j in range(-(-byte_count // 4))], (name, q_names)
        assert [len(levels) for levels in extras["levels"]] == [2 ** b for b in extras["bits"]]
        assert len(extras["scale"]) == len(extras["bias"]) == 9
        codes = glb.code_bytes(name)
        assert codes.shape[1] == 4 * len(q_names) and not np.any(codes[:, byte_count:]), name
    light = glb.scene_light()
    assert light is not None and light.shape == (9, 3)


@pytest.mark.parametrize("method", QUANTIZED)
def test_codes_equal_shprt_encoding_at_every_vertex(exports, sides, method, record_property):
    """At every glb vertex the fields cut MSB-first from b0.. of Q0, Q1, Q2 equal shprt's encoding (a codec
    rebuilt from the extras) of the matching Blender element's SHPRT_T* in glTF's frame, exactly; and
    shprt's packing of those codes equals the file's bytes."""
    figures = {}
    for name, data, elements, match in _meshes(exports, sides, method):
        extras = data["extras"]
        codec = codec_from_extras(extras)
        transfer = gltf_frame_transfer(elements["transfer"].astype(np.float64))[match]
        expected = np.stack([q.encode(transfer[:, k]) for k, q in enumerate(codec.quantizers)], axis=1)
        fields = unpack_fields_msb_first(data["code_bytes"], extras["bits"])
        differ = np.argwhere(fields != expected)
        assert differ.size == 0, (name, f"{len(differ)} fields differ, first (vertex, k): {differ[:5].tolist()}")
        byte_count = codec.bytes_per_vertex
        assert np.array_equal(codec.encode(transfer), data["code_bytes"][:, :byte_count]), name
        figures[name] = f"{fields.size} fields at {len(fields)} vertices equal"
    record_property("agreement", figures)
    print(method, figures)


@pytest.mark.parametrize("method", QUANTIZED)
def test_decoded_transfer_within_the_quantizer_bound(exports, sides, method, record_property):
    """levels[k][p_k] is within each coefficient's bound of the value that was encoded (half a step for a
    uniform quantizer; half the largest level gap, or the end overhang, for a table) and of the glb's own
    float _SHPRT_T; bias + scale * p equals the table for every uniform coefficient."""
    worst = {}
    for name, data, elements, match in _meshes(exports, sides, method):
        extras = data["extras"]
        all_values = gltf_frame_transfer(elements["transfer"].astype(np.float64))
        values = all_values[match]
        bounds = error_bounds(extras, all_values.min(axis=0), all_values.max(axis=0))
        fields = unpack_fields_msb_first(data["code_bytes"], extras["bits"])
        decoded = decode_by_levels(fields, extras["levels"])
        error = np.abs(decoded - values)
        assert np.all(error <= bounds + BOUND_SLACK_FLOAT64), (name, (error - bounds).max(axis=0))
        error32 = np.abs(decoded - data["transfer"])
        assert np.all(error32 <= bounds + BOUND_SLACK_FLOAT32), (name, (error32 - bounds).max(axis=0))
        uniform = np.array(extras["scale"]) > 0
        arithmetic = decode_arithmetic(fields, extras["scale"], extras["bias"])
        assert np.allclose(arithmetic[:, uniform], decoded[:, uniform], rtol=0, atol=ARITHMETIC_ATOL), name
        ratio = np.where(bounds > 0, error.max(axis=0) / np.where(bounds > 0, bounds, 1), 0)
        table = ~uniform
        half_gap = half_max_level_gap(extras)
        worst[name] = {"max_error_over_bound": round(float(ratio.max()), 4),
                       "table_error_over_half_max_gap": round(float(
                           (error.max(axis=0)[table] / half_gap[table]).max()), 4) if table.any() else None}
    record_property("agreement", worst)
    print(method, worst)


def test_float_method_has_no_codes(exports, sides):
    """A float bake exports _SHPRT_T* only, equal to the Blender side in glTF's frame as float32 (exactly:
    the exporter writes float32 roundings of the same float64 rotation), and extras method 'float' without
    bits or levels."""
    for name, data, elements, match in _meshes(exports, sides, "float"):
        assert data["code_bytes"].size == 0
        assert data["extras"]["method"] == "float" and "bits" not in data["extras"] and "levels" not in data["extras"]
        expected = gltf_frame_transfer(elements["transfer"].astype(np.float64))[match].astype(np.float32)
        assert np.array_equal(data["transfer"], expected), name


def test_format_doc_worked_example_decodes():
    """docs/FORMAT.md's worked example is self-consistent: for each method, its 'bytes' line cut MSB-first
    into the widths of its 'fields' line gives those bit strings and its 'p' codes (this decoder and
    shprt's); the widths fill the paper's bytes (M1 9, M2 and M3 6, M4 4); and it covers every method."""
    from shprt_addon.core.codec.bit_packing import unpack_fields
    from shprt_addon.core.codec.compression import QUANTIZED_METHODS
    example = format_doc_worked_example()
    for method, lines in example.items():
        code_bytes = np.array([[int(b, 16) for b in lines["bytes"] if b != "|"]], dtype=np.uint8)
        bits = [len(field) for field in lines["fields"]]
        p = unpack_fields_msb_first(code_bytes, bits)[0]
        assert p.tolist() == [int(x) for x in lines["p"]], method
        assert [int(field, 2) for field in lines["fields"]] == p.tolist(), method
        assert unpack_fields(code_bytes, bits)[0].tolist() == p.tolist(), method
        if method != "auto":
            assert sum(bits) == 8 * METHOD_BYTES[method], method
    assert list(example) == list(QUANTIZED_METHODS)

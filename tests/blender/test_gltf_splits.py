"""Vertices the exporter splits carry the codes of the Blender element they came from.

Two ways the exporter splits a Blender vertex (docs/NOTES-blender.md): split normals
(the flat cube: its bake is in the CORNER domain, one transfer per face corner)
and UV seams (the smooth UV sphere with its default UV map: POINT domain, one
transfer per vertex, several glb copies along the seam). The shprt data travels
as the exporter's own per-vertex attributes, so every copy must be right.
"""

import numpy as np
import pytest

from gltf_files import Glb, codec_from_extras, glb_mesh_data, match_elements, unpack_fields_msb_first
from shprt_addon.blender.export.gltf_export import gltf_frame_transfer

pytestmark = pytest.mark.blender

QUANTIZED = ("M1", "M2", "M3", "M4", "auto")


def _split_data(exports, sides, method, name):
    data = glb_mesh_data(Glb(exports[method]["glb"]), name)
    elements = sides[method]["objects"][name]
    match = match_elements(data["positions"], data["normals"], elements)
    fields = unpack_fields_msb_first(data["code_bytes"], data["extras"]["bits"])
    codec = codec_from_extras(data["extras"])
    transfer = gltf_frame_transfer(elements["transfer"].astype(np.float64))
    expected = np.stack([q.encode(transfer[:, k]) for k, q in enumerate(codec.quantizers)], axis=1)
    return data, elements, match, fields, expected


@pytest.mark.parametrize("method", QUANTIZED)
def test_flat_cube_corners(exports, sides, method):
    """The flat cube is baked per corner (CORNER domain) and exported as 24 vertices, 3 per position with
    normals 90 degrees apart; each copy carries its own corner's codes, and copies of one position differ
    (so a match by position alone would put wrong codes on some of them)."""
    data, elements, match, fields, expected = _split_data(exports, sides, method, "box")
    assert elements["domain"] == 'CORNER'
    assert len(data["positions"]) == 24
    assert np.array_equal(fields, expected[match])
    positions = np.round(data["positions"], 5)
    groups = {}
    for i, key in enumerate(map(tuple, positions)):
        groups.setdefault(key, []).append(i)
    assert len(groups) == 8 and all(len(g) == 3 for g in groups.values())
    differing = 0
    for copies in groups.values():
        normals = data["normals"][copies]
        assert np.allclose(normals @ normals.T, np.eye(3), atol=1e-5)
        assert len(set(match[copies].tolist())) == 3
        differing += len({tuple(row) for row in fields[copies]}) > 1
    assert differing > 0, "every position's three corners have equal codes: the test would not see a mix-up"


@pytest.mark.parametrize("method", QUANTIZED)
def test_uv_sphere_seam_copies(exports, sides, method):
    """The smooth UV sphere (POINT domain) is exported with more vertices than it has (its UV seam splits them);
    every copy of a vertex carries that vertex's codes and float transfer, identical across copies."""
    data, elements, match, fields, expected = _split_data(exports, sides, method, "ball")
    assert elements["domain"] == 'POINT'
    assert len(data["positions"]) > elements["element_count"], "no vertex was split: the seam case is not tested"
    assert set(match.tolist()) == set(range(elements["element_count"])), "some vertex is not in the glb"
    assert np.array_equal(fields, expected[match])
    split = [v for v in set(match.tolist()) if np.count_nonzero(match == v) > 1]
    assert split
    for vertex in split:
        copies = np.flatnonzero(match == vertex)
        assert np.all(fields[copies] == fields[copies[0]])
        assert np.all(data["transfer"][copies] == data["transfer"][copies[0]])
        assert np.all(data["code_bytes"][copies] == data["code_bytes"][copies[0]])

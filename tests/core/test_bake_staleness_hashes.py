"""The bake's fingerprints (core/bake/staleness.py): what changes them and what must not. No bpy."""

import numpy as np

from shprt_addon.core.bake.staleness import array_digest, combined_digest, geometry_hash, group_hash, light_hash

#: One float32 ulp at 1: the smallest move a stored float32 coordinate can make there.
ULP = float(np.finfo(np.float32).eps)


def _square():
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    return positions, np.array([[0, 1, 2], [0, 2, 3]])


def _samples():
    return np.array([[0.5, 0.5, 0.0]]), np.array([[0.0, 0.0, 1.0]])


def test_group_hash_ignores_the_order_of_parts_and_of_vertices():
    """The same triangles listed in another order of parts, or with their vertices renumbered (and an unused
    vertex added), hash the same: a file reopened may list its instances in another order."""
    square, cube_like = _square(), (np.eye(3), np.array([[0, 1, 2]]))
    light = np.ones((9, 3))
    reference = group_hash([square, cube_like], [_samples()], light)
    assert group_hash([cube_like, square], [_samples()], light) == reference
    positions, triangles = square
    order = np.array([2, 0, 3, 1])
    renumbered = np.vstack([positions[order], [[9.0, 9.0, 9.0]]])
    inverse = np.argsort(order)
    assert group_hash([(renumbered, inverse[triangles]), cube_like], [_samples()], light) == reference


def test_group_hash_changes_with_an_occluder_a_sample_point_or_the_light():
    square = _square()
    light = np.ones((9, 3))
    reference = group_hash([square], [_samples()], light)
    moved = (square[0] + [0.0, 0.0, 4 * ULP], square[1])
    assert group_hash([moved], [_samples()], light) != reference
    points, normals = _samples()
    assert group_hash([square], [(points + 0.25, normals)], light) != reference
    assert group_hash([square], [_samples()], 2 * light) != reference
    assert group_hash([square], [_samples()], None) != reference
    assert group_hash([square, square], [_samples()], light) != reference       # a repeat counts


def test_digests_see_dtype_shape_and_order():
    a = np.arange(6, dtype=np.int32)
    assert array_digest(a) != array_digest(a.astype(np.int64))
    assert array_digest(a) != array_digest(a.reshape(2, 3))
    assert array_digest(a, a[:0]) != array_digest(a)
    assert combined_digest(["x", "y"]) == combined_digest(["y", "x"]) != combined_digest(["x", "y", "y"])
    assert light_hash(None) == "" and len(light_hash(np.zeros((1, 3)))) == 16
    assert geometry_hash(*_samples()) == geometry_hash(*(x.astype(np.float32) for x in _samples()))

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

Which of the two a quantized file meets depends on the hash seed of the process that
imports it, so every import here runs in its own process (tests/blender/scripts/import_gltf.py)
with PYTHONHASHSEED fixed: one seed whose set order collides and one whose order does not,
found by predicting the importer's order in that process (no Blender needed). The outcome
of each test is then the same in every run, whatever this process's own hash seed:

- the float file imports exactly under both orders (passes);
- the quantized file's full round trip is a strict xfail that raises ImporterDefect only
  for the documented defects (any other difference fails, and a fixed importer XPASSes,
  which fails too, so the xfail cannot outlive the bug);
- the defect seen is the one the set order predicts (passes while Blender's bug is as documented).
"""

import os
import sys

import numpy as np
import pytest

from gltf_files import SCENE_OBJECTS, Glb, gltf_to_blender
from script_runner import REPO, SCRIPTS, run_result

pytestmark = pytest.mark.blender

IMPORTER_SET_ORDER = ("Blender's glTF importer starts its custom-attribute arrays in the primitive's order but "
                      "fills them in a set's order, so VEC3 and VEC4 attributes collide "
                      "(io_scene_gltf2 5.0.21, blender/imp/mesh.py)")
IMPORTER_U8_AS_COLOUR = "Blender's glTF importer turns UNSIGNED_BYTE VEC4 attributes into BYTE_COLOR (0..1 colours)"
#: The importer's error when two widths meet in one array (numpy's concatenate).
COLLISION_ERROR = "all the input array dimensions"
#: Imported positions are the glb's float32 values with the axes swapped back (exact).
POSITION_MATCH = 1e-6
#: Hash seeds searched for one order of each kind. A random order of three VEC3 and two VEC4
#: names is clear (widths in the primitive's places) with probability 3! 2! / 5! = 1/10, so
#: 256 seeds miss one with probability 0.9^256 < 1e-11.
HASH_SEEDS = range(256)
IMPORT_SCRIPT = os.path.join(SCRIPTS, "import_gltf.py")
ORDERS = ("colliding-order", "clear-order")


class ImporterDefect(AssertionError):
    """A documented defect of Blender's importer (IMPORTER_SET_ORDER or IMPORTER_U8_AS_COLOUR)."""


def run_import_script(glb, hash_seed, out):
    env = dict(os.environ, PYTHONHASHSEED=str(hash_seed))
    return run_result([sys.executable, IMPORT_SCRIPT, REPO, glb, out], cwd=REPO, env=env)


@pytest.fixture(scope="module")
def hash_seeds(exports):
    """{'colliding-order': seed, 'clear-order': seed}: the first seeds whose set order of the quantized
    file's custom attributes puts a width on another width's array (or on none)."""
    found = {}
    for seed in HASH_SEEDS:
        predicted = run_import_script(exports["M2"]["glb"], seed, "--predict")["collision_predicted"]
        kind = ORDERS[0] if any(predicted.values()) else ORDERS[1]
        found.setdefault(kind, seed)
        if len(found) == len(ORDERS):
            return found
    pytest.fail(f"no hash seed in {HASH_SEEDS} gave both kinds of set order: {found}")


@pytest.fixture(scope="module")
def imported(exports, hash_seeds, tmp_path_factory):
    """imported(method, order) -> (the script's result dict, {mesh/attribute: values}); each once a module."""
    done = {}

    def run(method, order):
        if (method, order) not in done:
            out = str(tmp_path_factory.mktemp("gltf_import") / f"{method}-{order}.npz")
            result = run_import_script(exports[method]["glb"], hash_seeds[order], out)
            with np.load(out) as arrays:
                done[method, order] = result, dict(arrays)
        return done[method, order]
    return run


def _candidates(imported_positions, glb_positions):
    """For each imported vertex, the glb vertices at its position (split copies share one)."""
    p = gltf_to_blender(glb_positions)
    return [np.flatnonzero(np.linalg.norm(p - q, axis=1) < POSITION_MATCH) for q in imported_positions]


def _matches(values, glb_values, candidates):
    return all(any(np.array_equal(values[i], glb_values[c]) for c in near) for i, near in enumerate(candidates))


def check_round_trip(glb, result, arrays):
    """Every mesh has the file's _SHPRT_* attributes: T as float vectors equal to the file's values at every
    vertex, Q equal to its code bytes. Raises ImporterDefect for the documented defects only."""
    if result["error"] is not None:
        if COLLISION_ERROR in result["error"] and any(result["collision_predicted"].values()):
            raise ImporterDefect(f"{IMPORTER_SET_ORDER}: the import failed")
        raise AssertionError(f"the import failed: {result['error'][-2000:]}")
    seen = set()
    for name in SCENE_OBJECTS:
        expected = sorted(a for a in glb.primitive(name)["attributes"] if a.startswith("_SHPRT_"))
        assert sorted(result["data_types"][name]) == expected, name
        candidates = _candidates(arrays[f"{name}/position"].astype(np.float64), glb.attribute(name, "POSITION"))
        assert all(c.size for c in candidates), f"{name}: an imported vertex is at no glb position"
        for attribute_name in expected:
            values = arrays[f"{name}/{attribute_name}"]
            if attribute_name.startswith("_SHPRT_Q"):
                if result["data_types"][name][attribute_name] == 'BYTE_COLOR':
                    codes = glb.attribute(name, attribute_name)
                    assert values.max() <= 1.0 < codes.max(), "a BYTE_COLOR that kept the bytes?"
                    seen.add(IMPORTER_U8_AS_COLOUR)
                    continue
                glb_values = glb.attribute(name, attribute_name).astype(np.float32)
            else:
                assert result["data_types"][name][attribute_name] == 'FLOAT_VECTOR', (name, attribute_name)
                glb_values = glb.attribute(name, attribute_name)
            assert _matches(values, glb_values, candidates), f"{name}.{attribute_name}: imported values differ"
    if seen:
        raise ImporterDefect("; ".join(sorted(seen)))


@pytest.mark.parametrize("order", ORDERS)
def test_float_import_keeps_shprt_attributes(exports, imported, order):
    """A float file (VEC3 attributes only) comes back whole under any set order."""
    result, arrays = imported("float", order)
    check_round_trip(Glb(exports["float"]["glb"]), result, arrays)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.xfail(strict=True, raises=ImporterDefect, reason=f"{IMPORTER_SET_ORDER}; {IMPORTER_U8_AS_COLOUR}")
def test_quantized_import_keeps_shprt_attributes(exports, imported, order):
    """What a user wants of a quantized file: the code bytes back. Blender 5.0 gives neither order that."""
    result, arrays = imported("M2", order)
    check_round_trip(Glb(exports["M2"]["glb"]), result, arrays)


@pytest.mark.parametrize("order", ORDERS)
def test_quantized_import_fails_as_the_set_order_predicts(exports, imported, order):
    """The defect is Blender's and follows its set order: a colliding order fails to import; a clear one
    imports the transfer exactly but turns every _SHPRT_Q into a BYTE_COLOR in [0, 1]."""
    result, arrays = imported("M2", order)
    glb = Glb(exports["M2"]["glb"])
    collides = any(result["collision_predicted"].values())
    assert collides == (order == "colliding-order")
    if collides:
        assert result["error"] is not None and COLLISION_ERROR in result["error"]
        return
    assert result["error"] is None
    with pytest.raises(ImporterDefect, match="BYTE_COLOR"):
        check_round_trip(glb, result, arrays)
    for name in SCENE_OBJECTS:
        quantized = [a for a in result["data_types"][name] if a.startswith("_SHPRT_Q")]
        assert quantized and all(result["data_types"][name][a] == 'BYTE_COLOR' for a in quantized), name

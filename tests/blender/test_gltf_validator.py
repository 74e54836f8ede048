"""The Khronos glTF-Validator accepts shprt's glTF files of every method (docs/INTERFACE.md: "no errors").

The validator is npm's gltf-validator at a pinned version, installed once into a
cache folder outside the repository (gltf_files.NODE_CACHE) and run by node on
the files that ``python -m shprt_addon bake --method M --gltf`` wrote.
"""

import json
import struct

import pytest

from gltf_files import METHODS, Glb, validate

pytestmark = pytest.mark.blender


@pytest.fixture(scope="module")
def reports(exports, validator, tmp_path_factory):
    """{method: validator report} for the six exports, one node run for all."""
    paths = {method: exports[method]["glb"] for method in METHODS}
    by_path = validate(validator, paths.values(), str(tmp_path_factory.mktemp("validator")))
    return {method: by_path[path] for method, path in paths.items()}


@pytest.mark.parametrize("method", METHODS)
def test_validator_reports_no_errors(reports, method, record_property):
    """Zero errors for each method's file; warnings, infos and hints are recorded (and listed on failure)."""
    report = reports[method]
    counts = {key: report[key] for key in ("numErrors", "numWarnings", "numInfos", "numHints")}
    record_property("validator", counts)
    print(f"{method}: {counts} (gltf-validator {report['validatorVersion']})")
    assert report["numErrors"] == 0, (method, counts, report["messages"])


def _write_glb(path, document, binary):
    text = json.dumps(document).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    with open(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(binary)))
        f.write(struct.pack("<II", len(text), 0x4E4F534A) + text)
        f.write(struct.pack("<II", len(binary), 0x004E4942) + binary)


def test_validator_catches_a_broken_accessor(exports, validator, tmp_path):
    """The harness is not vacuous: the M2 file with _SHPRT_Q0's count made larger than its bufferView
    holds gets errors from the same validator run, and the untouched copy written the same way gets none."""
    glb = Glb(exports["M2"]["glb"])
    _write_glb(tmp_path / "same.glb", glb.json, glb.bin)
    broken = json.loads(json.dumps(glb.json))
    q0 = broken["meshes"][0]["primitives"][0]["attributes"]["_SHPRT_Q0"]
    broken["accessors"][q0]["count"] += 1000
    _write_glb(tmp_path / "broken.glb", broken, glb.bin)
    result = validate(validator, [tmp_path / "same.glb", tmp_path / "broken.glb"], str(tmp_path))
    assert result[str(tmp_path / "same.glb")]["numErrors"] == 0
    assert result[str(tmp_path / "broken.glb")]["numErrors"] > 0

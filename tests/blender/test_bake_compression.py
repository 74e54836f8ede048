"""Quantized bakes through Blender: packed codes as INT attributes that survive save and reload bit-exactly,
the codec in the mesh metadata, the report's error figures, re-bakes and failures.

The format (bake_attributes.py): SHPRT_Q0, Q1, Q2 are INT attributes in the domain of
SHPRT_T0, each holding 4 bytes of a vertex's code stream big-endian (b0 most
significant); the codec (bits, levels, kinds, bias, step) is mesh['shprt']['codec'].
The tests read the words with their own reader, not the add-on's.
"""

import math
import os

import bpy
import numpy as np
import pytest

from bake_scenes import REPO, bake, cube, grid, read_json, run_cli, save_blend, snapshot, transfer_of
from shprt_addon.blender.scene.bake_inputs import BakeInputError
from shprt_addon.core.codec import compression
from shprt_addon.core.codec.bit_packing import pack_fields, unpack_fields
from shprt_addon.core.codec.compression import CompressionSettings, codec_from_metadata
from shprt_addon.core.bake.transfer import BakeCancelled

pytestmark = pytest.mark.blender

HDRI = os.path.join(REPO, "sample_scenes", "courtyard.exr")

#: Rays per vertex: the figures need a real spread of values, not accuracy.
RAYS = 32

#: The CLI arguments of each method's bake. M3 runs with --quantizer midtread and --hdri courtyard.exr,
#: so that one report has a light.
CLI_ARGS = {"M1": ["--method", "M1"], "M2": ["--method", "M2"],
            "M3": ["--method", "M3", "--quantizer", "midtread", "--hdri", HDRI], "M4": ["--method", "M4"],
            "auto32": ["--method", "auto", "--budget", "32"], "auto48": ["--method", "auto", "--budget", "48"],
            "auto64": ["--method", "auto", "--budget", "64"]}

#: (method name in the report, bytes per vertex): 72, 48, 48, 32 bits; auto its budget / 8. Each is one
#: CLI process (about 0.7 s); auto32 and auto64 differ from auto48 only in the budget, which
#: tests/core/test_compression.py covers in-process, so their CLI runs are in the slow set.
METHODS = [("M1", 9), ("M2", 6), ("M3", 6), ("M4", 4),
           pytest.param("auto32", 4, marks=pytest.mark.slow, id="auto32"), ("auto48", 6),
           pytest.param("auto64", 8, marks=pytest.mark.slow, id="auto64")]
METHOD_IDS = ["M1", "M2", "M3", "M4", "auto32", "auto48", "auto64"]

#: Keys of a quantized report entry (compression_metrics.py defines them).
ERROR_KEYS = {"bytes_per_vertex", "range", "mse", "psnr_by_coefficient", "coefficient_psnr", "max_abs_error",
              "shaded_rms_percent", "shaded_max_percent", "shaded_psnr", "exact", "energy_by_coefficient"}
SHADED_KEYS = ("shaded_rms_percent", "shaded_max_percent", "shaded_psnr")

#: The attributes store float32 roundings of the float64 transfer the codec saw: a stored value is within
#: half a float32 ulp (2^-24 relative) of the original.
FLOAT32_RELATIVE = 2.0 ** -24
#: A stored value this close (relative) to a decision threshold may have been on its other side before
#: the rounding; everywhere else its code must be the stored code. Twice the rounding, for the threshold's own.
NEAR_THRESHOLD_RELATIVE = 2 * FLOAT32_RELATIVE
#: Such a value's two candidate levels are equally far from it, up to the roundings of value and levels.
TIE_RELATIVE = 4 * FLOAT32_RELATIVE

#: The report measures errors against the float64 transfer, the tests against the float32 attributes:
#: the two max errors differ by the float32 rounding of the largest |T| (1.02 here, A_1 Y_10 of the
#: open ground: 6e-8), within twice 2^-24.
REPORT_MAX_ERROR_ATOL = 2 * FLOAT32_RELATIVE


def _scene_file(path):
    """A ground grid (POINT domain) and a flat-shaded box on it (CORNER domain: 24 corners)."""
    grid(bpy.context.scene, "ground", segments=8)
    cube(bpy.context.scene, "box", size=0.5, location=(0.2, -0.1, 0.25))
    return save_blend(path)


class _CliBakes:
    """One CLI bake per method (CLI_ARGS) of one small file without a world, run when first asked for and
    kept, so no test waits for more than one process: baked[name] is (saved .blend, report dict)."""

    def __init__(self, folder):
        self.folder, self.runs = folder, {}
        bpy.ops.wm.read_homefile(use_empty=True)
        self.source = _scene_file(folder / "scene.blend")

    def __getitem__(self, name):
        if name not in self.runs:
            blend, report = self.folder / f"{name}.blend", self.folder / f"{name}.json"
            result = run_cli("bake", self.source, "--rays", RAYS, *CLI_ARGS[name], "--save", blend, "--report", report)
            assert result.returncode == 0, result
            self.runs[name] = (str(blend), read_json(report))
        return self.runs[name]


@pytest.fixture(scope="module")
def baked(addon, tmp_path_factory):
    return _CliBakes(tmp_path_factory.mktemp("compression"))


def _stored_packed(mesh, names):
    """(e, 4 * len(names)) uint8: each INT attribute's value as 4 big-endian bytes, Q0 first."""
    columns = []
    for name in names:
        attribute = mesh.attributes[name]
        words = np.empty(len(attribute.data), dtype=np.int32)
        attribute.data.foreach_get("value", words)
        columns.append(words.astype(">i4").view(np.uint8).reshape(-1, 4))
    return np.concatenate(columns, axis=1)


def _thresholds(quantizer):
    """Decision thresholds of nearest-level coding: midpoints of adjacent levels (uniform kinds included)."""
    levels = quantizer.levels
    return 0.5 * (levels[1:] + levels[:-1])


def _bytes_of(entry, method_name, nominal):
    """The bytes per vertex a mesh's report entry must show: the method's, except that auto may store fewer
    (its budget is a ceiling, and of equal distortions the DP takes the fewest bits: more bits that lower no
    coefficient's distortion are not spent). The box's 24 corners hold few distinct values: exact in 5 bytes
    while its side corners on the ground came out black; since they see the quarter space in front of them
    (issue 12's seam fix) it takes 6 bytes, not exact. The ground always uses the whole budget (asserted by
    the callers)."""
    if method_name.startswith("auto") and entry["name"] != "ground":
        assert entry["bytes_per_vertex"] <= nominal
        return entry["bytes_per_vertex"]
    return nominal


def _check_mesh(mesh, method_name, bytes_per_vertex):
    """The Q attributes, the codec and the codes of one reopened mesh; returns (decoded, stored transfer)."""
    q_names = sorted(a.name for a in mesh.attributes if a.name.startswith("SHPRT_Q"))
    assert q_names == [f"SHPRT_Q{j}" for j in range(-(-bytes_per_vertex // 4))]
    domain = mesh.attributes["SHPRT_T0"].domain
    for name in q_names:
        assert mesh.attributes[name].data_type == 'INT' and mesh.attributes[name].domain == domain
    codec = codec_from_metadata(mesh["shprt"]["codec"].to_dict())
    assert codec.method == method_name and codec.bytes_per_vertex == bytes_per_vertex
    stream = _stored_packed(mesh, q_names)
    assert not stream[:, bytes_per_vertex:].any(), "bytes past the method's are 0"
    packed = stream[:, :bytes_per_vertex]
    codes = unpack_fields(packed, codec.bits)
    assert np.array_equal(pack_fields(codes, codec.bits), packed), "unused trailing bits are 0"
    stored = transfer_of(mesh).astype(np.float64)
    for k, q in enumerate(codec.quantizers):
        again = q.encode(stored[:, k])
        thresholds = _thresholds(q)
        if thresholds.size:
            gap = np.abs(stored[:, k, None] - thresholds[None, :]).min(axis=1)
            near = gap <= NEAR_THRESHOLD_RELATIVE * np.abs(stored[:, k])
        else:
            near = np.zeros(len(stored), dtype=bool)
        assert np.array_equal(again[~near], codes[~near, k]), f"coefficient {k}: stored codes differ"
        # Near a threshold (or on a repeated level) either side is as near: the two levels tie.
        x = stored[near, k]
        tie = np.abs(np.abs(q.levels[again[near]] - x) - np.abs(q.levels[codes[near, k]] - x))
        assert np.all(tie <= TIE_RELATIVE * np.maximum(np.abs(x), 1.0)), f"coefficient {k}"
    return codec.decode(packed), stored


@pytest.mark.parametrize("method_name, bytes_per_vertex", METHODS, ids=METHOD_IDS)
def test_packed_codes_survive_save_and_reload(baked, method_name, bytes_per_vertex):
    """After bake --method X --save, the reopened file has exactly ceil(bytes / 4) SHPRT_Q* INT attributes in
    SHPRT_T0's domain (POINT for the grid, CORNER for the box); the codec rebuilt from mesh['shprt']['codec']
    unpacks them to exactly the codes it gives the stored float transfer (except a value within float32
    rounding of a threshold, whose two levels are then equally near), and padding bits and bytes are 0."""
    blend, report = baked[method_name]
    entries = {o["name"]: o for o in report["objects"]}
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    domains = {}
    for name in ("ground", "box"):
        mesh = bpy.data.objects[name].data
        _check_mesh(mesh, method_name, _bytes_of(entries[name], method_name, bytes_per_vertex))
        domains[name] = mesh.attributes["SHPRT_Q0"].domain
    assert domains == {"ground": 'POINT', "box": 'CORNER'}


@pytest.mark.parametrize("method_name, bytes_per_vertex", METHODS, ids=METHOD_IDS)
def test_report_carries_the_error_figures(baked, method_name, bytes_per_vertex):
    """Each object's report entry has bytes_per_vertex (9 / 6 / 6 / 4 / budget / 8; the ground, which is not
    exact, uses auto's whole budget) and every error key,
    the shaded ones null without a world or --hdri; its max_abs_error is what the stored codes decode to,
    against the stored floats (up to float32 rounding); 'exact' is max_abs_error == 0, and then the PSNR is
    null (infinite: JSON has no inf), else a finite number; energy shares add to 1."""
    blend, report = baked[method_name]
    assert report["method"] == method_name and (report["light"] is None) == ("--hdri" not in CLI_ARGS[method_name])
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    for entry in report["objects"]:
        assert ERROR_KEYS <= set(entry), ERROR_KEYS - set(entry)
        expected = _bytes_of(entry, method_name, bytes_per_vertex)
        assert entry["bytes_per_vertex"] == expected
        if entry["name"] == "ground":
            assert expected == bytes_per_vertex and not entry["exact"]
        assert all((entry[key] is None) == (report["light"] is None) for key in SHADED_KEYS)
        assert len(entry["psnr_by_coefficient"]) == 9
        assert entry["exact"] is (entry["max_abs_error"] == 0.0)
        assert (entry["coefficient_psnr"] is None) if entry["exact"] else entry["coefficient_psnr"] > 0
        assert sum(entry["energy_by_coefficient"]) == pytest.approx(1.0, rel=1e-12)
        decoded, stored = _check_mesh(bpy.data.objects[entry["name"]].data, method_name, expected)
        assert entry["max_abs_error"] == pytest.approx(np.abs(decoded - stored).max(), abs=REPORT_MAX_ERROR_ATOL)


def _psnr(baked, name):
    return {o["name"]: math.inf if o["exact"] else o["coefficient_psnr"] for o in baked[name][1]["objects"]}


def test_auto48_beats_m2_and_m3_in_the_reports(baked):
    """On the same (deterministic) bake, auto48's coefficient PSNR is >= M2's and M3's, object by object, as
    the exact allocation promises (Ko & Ko's layout is one of the allocations it weighs)."""
    auto, m2, m3 = _psnr(baked, "auto48"), _psnr(baked, "M2"), _psnr(baked, "M3")
    for obj in ("ground", "box"):
        assert auto[obj] >= max(m2[obj], m3[obj])


@pytest.mark.slow
def test_auto32_beats_m4_in_the_reports(baked):
    """auto32's coefficient PSNR is >= M4's, object by object (slow: one more CLI run)."""
    auto, m4 = _psnr(baked, "auto32"), _psnr(baked, "M4")
    for obj in ("ground", "box"):
        assert auto[obj] >= m4[obj]


def test_report_with_a_light_has_shaded_figures(baked):
    """With --hdri the shaded RMS %, max % and PSNR are numbers: 0 < RMS <= max, and the PSNR is
    20 log10(100 / RMS %) (both are relative to the brightest vertex); M3's uniform fields are mid-tread."""
    blend, report = baked["M3"]
    assert report["quantizer"] == "midtread" and report["light"] is not None
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    for entry in report["objects"]:
        rms, peak = entry["shaded_rms_percent"], entry["shaded_max_percent"]
        assert 0 < rms <= peak
        assert entry["shaded_psnr"] == pytest.approx(20 * math.log10(100 / rms), rel=1e-9)
        codec = bpy.data.objects[entry["name"]].data["shprt"]["codec"].to_dict()
        assert codec["quantizer"] == "midtread" and codec["quantizers"] == ["midtread"] * 5 + ["lloyd-max"] * 4


def test_quantized_method_refuses_four_bands(tmp_path, scene):
    """--method M2 --bands 4 exits 2 with one 'shprt: error:' line that names float, before anything is read
    or written."""
    source = _scene_file(tmp_path / "scene.blend")
    out, report = tmp_path / "out.blend", tmp_path / "report.json"
    result = run_cli("bake", source, "--method", "M2", "--bands", 4, "--save", out, "--report", report)
    assert result.returncode == 2, result
    assert len(result.shprt_lines) == 1 and len(result.errors) == 1, result
    assert "float" in result.errors[0] and "Traceback" not in result.stderr
    assert not out.exists() and not report.exists()


# --------------------------------------------------------------------------- in-process

def _pair(scene):
    return grid(scene, "ground", segments=6), cube(scene, "box", size=0.5, location=(0, 0, 0.25))


def test_packed_bytes_are_identical_after_save_and_reload(scene, tmp_path):
    """The INT words of an M3 bake (Lloyd-Max levels in the metadata) read back bit for bit after
    save_as_mainfile and open_mainfile, and so does the codec's level table."""
    _pair(scene)
    bake(bpy.data.objects, rays=RAYS, compression=CompressionSettings("M3"))
    names = ["SHPRT_Q0", "SHPRT_Q1"]
    before = {o.name: (_stored_packed(o.data, names), o.data["shprt"]["codec"].to_dict()) for o in bpy.data.objects}
    path = save_blend(tmp_path / "m3.blend")
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    for name, (packed, codec) in before.items():
        mesh = bpy.data.objects[name].data
        assert np.array_equal(_stored_packed(mesh, names), packed)
        assert mesh["shprt"]["codec"].to_dict() == codec


def test_rebake_with_float_removes_the_packed_codes(scene):
    """A float bake after an M1 bake (Q0..Q2) leaves no SHPRT_Q* attribute and no codec in the metadata; an
    M4 bake after M1 leaves Q0 only, none stale."""
    objects = _pair(scene)
    bake(objects, rays=RAYS, compression=CompressionSettings("M1"))
    assert {"SHPRT_Q0", "SHPRT_Q1", "SHPRT_Q2"} <= set(objects[0].data.attributes.keys())
    bake(objects, rays=RAYS, compression=CompressionSettings("M4"))
    for obj in objects:
        assert [a.name for a in obj.data.attributes if a.name.startswith("SHPRT_Q")] == ["SHPRT_Q0"]
    bake(objects, rays=RAYS)
    for obj in objects:
        assert not [a.name for a in obj.data.attributes if a.name.startswith("SHPRT_Q")]
        assert "codec" not in obj.data["shprt"] and "SHPRT_T0" in obj.data.attributes


def _fail_on_call(original, n, calls):
    """Codec.encode that raises on its ``n``-th call (1-based), counting calls in the list ``calls``."""

    def encode(codec, transfer):
        calls.append(1)
        if len(calls) == n:
            raise ValueError("injected codec failure")
        return original(codec, transfer)
    return encode


def test_failed_quantized_bake_leaves_the_previous_attributes(scene, monkeypatch):
    """Over an M2 bake: an M4 bake whose codec fails on the second mesh (after the first mesh was encoded),
    one cancelled during the second mesh's trace, and one refused (M2 with 4 bands) each raise and leave both
    meshes' attributes (Q codes included), metadata and active colors exactly as they were."""
    objects = _pair(scene)
    bake(objects, rays=RAYS, compression=CompressionSettings("M2"))
    before = {o.name: snapshot(o.data) for o in objects}
    assert "SHPRT_Q1" in before["ground"]["attributes"]

    calls = []
    with monkeypatch.context() as patch:
        patch.setattr(compression.Codec, "encode", _fail_on_call(compression.Codec.encode, 2, calls))
        with pytest.raises(ValueError, match="injected"):
            bake(objects, rays=RAYS, compression=CompressionSettings("M4"))
    assert len(calls) == 2
    assert {o.name: snapshot(o.data) for o in objects} == before

    ground_points = len(objects[0].data.vertices)
    with pytest.raises(BakeCancelled):
        done = []
        bake(objects, rays=1024, workers=1, compression=CompressionSettings("M4"),
             progress=lambda d, total: done.append(d),
             should_cancel=lambda: bool(done) and done[-1] >= ground_points)
    assert {o.name: snapshot(o.data) for o in objects} == before

    with pytest.raises(BakeInputError, match="float"):
        bake(objects, bands=4, rays=RAYS, compression=CompressionSettings("M2"))
    assert {o.name: snapshot(o.data) for o in objects} == before

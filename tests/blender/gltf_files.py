"""Helpers for the glTF tests: a GLB reader and decoder of their own, the test scene, exports, the validator.

Imported by tests/blender/test_gltf_*.py (pytest puts this folder on sys.path).

Independence: the reader and the decoder here use neither shprt's code
(core/codec/bit_packing.py, core/codec/compression.py) nor Blender's glTF importer. They
follow docs/INTERFACE.md's words: a 12-byte header, a JSON chunk and a BIN chunk;
accessors read through their bufferView's byteOffset and byteStride; the code
bytes b0, b1, ... are Q0's four components, then Q1's, then Q2's; the fields are
cut from that stream most significant bit first (numpy's unpackbits order); the
coefficient k of a vertex is levels[k][p_k]. The SH basis used to turn transfer
back into Blender's frame is written out from its closed forms.

Run as a script, ``python gltf_files.py make-scene OUT.blend`` writes the test scene
(it runs in a subprocess so that the test process's Blender state is not touched).
"""

import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HDRI = os.path.join(REPO, "sample_scenes", "courtyard.exr")

#: Every method the bake CLI accepts (docs/INTERFACE.md and cli.py).
METHODS = ("float", "M1", "M2", "M3", "M4", "auto")
#: Bytes of packed codes per vertex, and so how many _SHPRT_Q attributes (4 bytes each).
METHOD_BYTES = {"M1": 9, "M2": 6, "M3": 6, "M4": 4, "auto": 6}   # auto: at most (--budget 48)
#: Rays per vertex of the test bakes: the values only have to vary, not converge.
RAYS = 32

# ----------------------------------------------------------------------------- GLB reading

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
COMPONENT_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
TYPE_WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
UNSIGNED_BYTE = 5121
FLOAT = 5126


class Glb:
    """A .glb file read from its bytes: ``json`` (dict) and ``bin`` (bytes of the BIN chunk)."""

    def __init__(self, path):
        with open(path, "rb") as f:
            data = f.read()
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        assert magic == GLB_MAGIC and version == 2, (magic, version)
        assert length == len(data), f"header length {length} but the file has {len(data)} bytes"
        json_length, json_type = struct.unpack_from("<II", data, 12)
        assert json_type == CHUNK_JSON and json_length % 4 == 0, (hex(json_type), json_length)
        self.json = json.loads(data[20:20 + json_length].decode("utf-8"))
        offset = 20 + json_length
        self.bin = b""
        if offset < length:
            bin_length, bin_type = struct.unpack_from("<II", data, offset)
            assert bin_type == CHUNK_BIN and bin_length % 4 == 0, (hex(bin_type), bin_length)
            self.bin = data[offset + 8:offset + 8 + bin_length]
            assert self.json["buffers"][0].get("uri") is None
            assert self.json["buffers"][0]["byteLength"] <= bin_length

    def accessor_info(self, index):
        return self.json["accessors"][index]

    def accessor(self, index):
        """(count, components) array of an accessor, in its own component type (not normalised)."""
        acc = self.json["accessors"][index]
        assert "sparse" not in acc, "sparse accessors are not expected here"
        dtype = np.dtype(COMPONENT_DTYPES[acc["componentType"]])
        width = TYPE_WIDTHS[acc["type"]]
        view = self.json["bufferViews"][acc["bufferView"]]
        assert view["buffer"] == 0
        element = width * dtype.itemsize
        stride = view.get("byteStride", element)
        assert stride >= element
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        count = acc["count"]
        end = start + stride * (count - 1) + element
        assert end <= view.get("byteOffset", 0) + view["byteLength"] <= len(self.bin), "accessor past its view"
        raw = np.frombuffer(self.bin, dtype=np.uint8)
        rows = np.lib.stride_tricks.as_strided(raw[start:end], shape=(count, element), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)

    def mesh(self, name):
        matches = [m for m in self.json["meshes"] if m.get("name") == name]
        assert len(matches) == 1, f"{len(matches)} glTF meshes named {name!r}"
        return matches[0]

    def mesh_names(self):
        return [m.get("name") for m in self.json.get("meshes", [])]

    def primitive(self, name):
        """The one primitive of mesh ``name`` (the test meshes have one material slot at most)."""
        primitives = self.mesh(name)["primitives"]
        assert len(primitives) == 1, f"mesh {name!r} has {len(primitives)} primitives"
        return primitives[0]

    def attribute(self, name, attribute):
        return self.accessor(self.primitive(name)["attributes"][attribute])

    def shprt_extras(self, name):
        return (self.mesh(name).get("extras") or {}).get("shprt")

    def scene_light(self):
        """(k, 3) float64 scenes[0].extras.shprt_light, or None."""
        light = (self.json["scenes"][0].get("extras") or {}).get("shprt_light")
        return None if light is None else np.array(light, dtype=np.float64)

    def float_transfer(self, name, coefficients):
        """(n, coefficients) float32 transfer from _SHPRT_T0, _SHPRT_T1, ... (coefficient 3j + c is Tj[c])."""
        columns = [self.attribute(name, f"_SHPRT_T{j}") for j in range(-(-coefficients // 3))]
        return np.concatenate(columns, axis=1)[:, :coefficients]

    def code_bytes(self, name):
        """(n, 4 * Q-count) uint8: b0, b1, ... = Q0's components, then Q1's, then Q2's."""
        attributes = self.primitive(name)["attributes"]
        columns, j = [], 0
        while f"_SHPRT_Q{j}" in attributes:
            info = self.accessor_info(attributes[f"_SHPRT_Q{j}"])
            assert (info["componentType"], info["type"], info.get("normalized", False)) == \
                (UNSIGNED_BYTE, "VEC4", False), info
            columns.append(self.accessor(attributes[f"_SHPRT_Q{j}"]))
            j += 1
        return np.concatenate(columns, axis=1) if columns else np.zeros((0, 0), np.uint8)


# ----------------------------------------------------------------------------- decoding

def unpack_fields_msb_first(code_bytes, bits):
    """(n, k) int64 fields p_0 .. p_k-1 cut from (n, bytes) uint8, most significant bit of b0 first.

    np.unpackbits lists each byte's bits from the most significant; field k is the
    bits[k] bits after the first sum(bits[:k]) of the stream. The bits after the last
    field must be 0 (docs/INTERFACE.md: unused trailing bits and bytes are 0).
    """
    stream = np.unpackbits(np.asarray(code_bytes, dtype=np.uint8), axis=1)
    assert stream.shape[1] >= sum(bits), (stream.shape, bits)
    fields = np.zeros((stream.shape[0], len(bits)), dtype=np.int64)
    offset = 0
    for k, width in enumerate(bits):
        for bit in range(offset, offset + width):
            fields[:, k] = 2 * fields[:, k] + stream[:, bit]
        offset += width
    assert not np.any(stream[:, offset:]), "non-zero bits after the last field"
    return fields


def decode_by_levels(fields, levels):
    """(n, k) float64: coefficient k = levels[k][p_k]."""
    return np.stack([np.asarray(levels[k], dtype=np.float64)[fields[:, k]] for k in range(fields.shape[1])], axis=1)


def decode_arithmetic(fields, scale, bias):
    """(n, k) float64: bias[k] + scale[k] * p_k (uniform quantizers; Lloyd-Max has scale 0)."""
    return np.asarray(bias, dtype=np.float64) + np.asarray(scale, dtype=np.float64) * fields


def error_bounds(extras, low, high):
    """(k,) largest |decoded - value| a coefficient's quantizer allows for values in [low[k], high[k]].

    Uniform (scale > 0): half a step. Any table (Lloyd-Max included): a value between
    two levels goes to the nearer one, so half the largest gap between neighbours;
    a value beyond the end levels (a Lloyd-Max level is its bin's centroid, inside
    the range) is its distance to the end level.
    """
    bounds = []
    for k, levels in enumerate(extras["levels"]):
        levels = np.asarray(levels, dtype=np.float64)
        if extras["scale"][k] > 0:
            bounds.append(0.5 * extras["scale"][k])
            continue
        gaps = np.diff(levels)
        half_gap = 0.5 * float(gaps.max()) if gaps.size else 0.0
        bounds.append(max(half_gap, float(levels[0] - low[k]), float(high[k] - levels[-1]), 0.0))
    return np.array(bounds)


def half_max_level_gap(extras):
    """(k,) half the largest gap between neighbouring levels of each table."""
    return np.array([0.5 * float(np.diff(np.asarray(levels, float)).max()) if len(levels) > 1 else 0.0
                     for levels in extras["levels"]])


# ----------------------------------------------------------------------------- frames and SH

#: glTF (x, y, z) = Blender (x, z, -y) (docs/INTERFACE.md): glTF vector = C @ Blender vector.
BLENDER_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def gltf_to_blender(vectors):
    """(n, 3) glTF-frame vectors in Blender's frame: (x, y, z) -> (x, -z, y)."""
    return np.asarray(vectors, dtype=np.float64) @ BLENDER_TO_GLTF


def sh_basis_9(directions):
    """(n, 9) real SH of 3 bands, docs/INTERFACE.md's basis, from the closed forms its constants round."""
    d = np.asarray(directions, dtype=np.float64)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    c0 = 0.5 / math.sqrt(math.pi)                  # 0.282095
    c1 = math.sqrt(3.0 / (4.0 * math.pi))          # 0.488603
    c2 = 0.5 * math.sqrt(15.0 / math.pi)           # 1.092548
    c20 = 0.25 * math.sqrt(5.0 / math.pi)          # 0.315392
    c22 = 0.25 * math.sqrt(15.0 / math.pi)         # 0.546274
    return np.stack([np.full_like(x, c0), c1 * y, c1 * z, c1 * x, c2 * x * y, c2 * y * z,
                     c20 * (3 * z * z - 1), c2 * x * z, c22 * (x * x - y * y)], axis=1)


def spiral_directions(count):
    """(count, 3) unit vectors spread over the sphere (a golden-angle spiral)."""
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def gltf_to_blender_sh_matrix(directions=64):
    """(9, 9) M with Blender-frame coefficients = M @ glTF-frame coefficients, by least squares.

    A glTF-frame expansion f_g(w_g) = sum T_k Y_k(w_g) is the same function of the
    physical direction as f_b(w_b) = f_g(C w_b); both are in the span of the 9
    functions, so Y(C w) = Y(w) M at every direction and T_b = M T_g.
    """
    w = spiral_directions(directions)
    m, *_ = np.linalg.lstsq(sh_basis_9(w), sh_basis_9(w @ BLENDER_TO_GLTF.T), rcond=None)
    return m


# ----------------------------------------------------------------------------- Blender side

def blender_elements(obj):
    """The per-element data of a baked mesh object, in the mesh's own (local) Blender coordinates.

    Returns dict: domain ('POINT' or 'CORNER'), positions (e, 3) float64, normals (e, 3)
    float64 (vertex normals or corner normals), vertex (e,) int64 (the element's vertex),
    transfer (e, 9) float32 (SHPRT_T*), and element_count.
    """
    from bake_scenes import corner_vertices, transfer_of
    mesh = obj.data
    domain = mesh.attributes["SHPRT_T0"].domain
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3).astype(np.float64)
    if domain == 'POINT':
        normals = np.empty(len(mesh.vertices) * 3, np.float32)
        mesh.vertices.foreach_get("normal", normals)
        vertex = np.arange(len(mesh.vertices))
    else:
        normals = np.empty(len(mesh.loops) * 3, np.float32)
        mesh.corner_normals.foreach_get("vector", normals)
        vertex = corner_vertices(mesh).astype(np.int64)
    return {"domain": domain, "positions": co[vertex], "normals": normals.reshape(-1, 3).astype(np.float64),
            "vertex": vertex, "transfer": transfer_of(mesh), "element_count": len(vertex)}


#: Vertex positions go through float32 once (Blender's mesh and the glb both hold
#: float32; the axis swap is exact): a match is far closer than this, and the test
#: meshes' vertices are > 0.05 apart.
POSITION_MATCH = 1e-6
#: Unit normals in float32 after the exporter's normalisation: a match has cosine
#: within ~1e-6 of 1; the flat cube's three normals at a vertex are 90 degrees apart.
NORMAL_MATCH = 0.9999


def match_elements(glb_positions, glb_normals, elements):
    """(n,) int64: for every glb vertex, the Blender element it came from.

    By position (converted to Blender's frame) and, where the domain is CORNER, by
    normal among that vertex's corners. Asserts each match is unambiguous: one vertex
    within POSITION_MATCH, and corners that fit the normal all carry the same transfer.
    """
    p = gltf_to_blender(glb_positions)
    n = gltf_to_blender(glb_normals)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    en = elements["normals"] / np.maximum(np.linalg.norm(elements["normals"], axis=1, keepdims=True), 1e-30)
    out = np.empty(len(p), dtype=np.int64)
    for i in range(len(p)):
        distance = np.linalg.norm(elements["positions"] - p[i], axis=1)
        near = np.flatnonzero(distance < POSITION_MATCH)
        assert near.size and len(set(elements["vertex"][near].tolist())) == 1, \
            f"glb vertex {i} at {p[i]} matches Blender vertices {sorted(set(elements['vertex'][near].tolist()))}"
        if elements["domain"] == 'CORNER':
            cosines = en[near] @ n[i]
            fit = near[cosines > NORMAL_MATCH]
            assert fit.size, f"glb vertex {i}: no corner of vertex {elements['vertex'][near[0]]} has normal {n[i]}"
            assert np.all(elements["transfer"][fit] == elements["transfer"][fit[0]]), \
                f"glb vertex {i}: corners with the same normal carry different transfer"
            out[i] = fit[0]
        else:
            out[i] = near[0]
    return out


# ----------------------------------------------------------------------------- the test scene

SCENE_OBJECTS = ("ground", "box", "ball")


def make_scene(path):
    """Write the test scene: a ground grid (POINT domain), a flat rotated cube (CORNER domain:
    its corners split three ways) and a smooth UV sphere with its default UV map (seams make the
    exporter split vertices), the last two placed by their object transforms."""
    sys.path[:0] = [os.path.dirname(os.path.abspath(__file__)), REPO]
    import bpy
    from bake_scenes import cube, grid, reset_blender, save_blend
    scene = reset_blender()
    grid(scene, "ground", segments=4)
    box = cube(scene, "box", size=0.5)
    box.location, box.rotation_euler = (0.5, -0.2, 0.25), (0.0, 0.0, math.radians(30))
    bpy.ops.mesh.primitive_uv_sphere_add(segments=12, ring_count=6, radius=0.4, location=(-0.5, 0.2, 0.55))
    ball = bpy.context.active_object
    ball.name = ball.data.name = "ball"
    ball.data.shade_smooth()
    assert "UVMap" in ball.data.uv_layers
    save_blend(path)


def run_python(args, timeout=120):
    completed = subprocess.run([sys.executable, *map(str, args)], cwd=REPO, capture_output=True,
                               text=True, timeout=timeout)
    assert completed.returncode == 0, (args, completed.stdout[-3000:], completed.stderr[-3000:])
    return completed


_BUILT = {}


def method_exports(folder):
    """{method: {'blend', 'glb', 'json', 'stdout', 'stderr'}}: the test scene baked with every method by
    ``python -m shprt_addon bake --hdri courtyard.exr --save --gltf --report`` (built once per session).

    Two bakes run at a time (importing bpy is most of each one's second; the machine has two cores).
    """
    if "exports" in _BUILT:
        return _BUILT["exports"]
    os.makedirs(folder, exist_ok=True)
    scene = os.path.join(folder, "scene.blend")
    run_python([os.path.abspath(__file__), "make-scene", scene])
    exports = {}
    for pair in (METHODS[i:i + 2] for i in range(0, len(METHODS), 2)):
        running = {}
        for method in pair:
            out = {kind: os.path.join(folder, f"{method}.{kind}") for kind in ("blend", "glb", "json")}
            command = [sys.executable, "-m", "shprt_addon", "bake", scene, "--method", method, "--rays", str(RAYS),
                       "--hdri", HDRI, "--save", out["blend"], "--gltf", out["glb"], "--report", out["json"]]
            running[method] = (out, subprocess.Popen(command, cwd=REPO, stdout=subprocess.PIPE,
                                                     stderr=subprocess.PIPE, text=True))
        for method, (out, process) in running.items():
            stdout, stderr = process.communicate(timeout=120)
            assert process.returncode == 0, (method, stdout[-3000:], stderr[-3000:])
            out.update(stdout=stdout, stderr=stderr)
            exports[method] = out
    _BUILT["exports"] = exports
    return exports


def blender_sides(exports):
    """{method: {'light': (k, 3) float64 or None, 'objects': {name: blender_elements(...)}}},
    read from each method's saved .blend in this process (once a session); leaves an empty file open."""
    if "sides" in _BUILT:
        return _BUILT["sides"]
    import bpy
    from shprt_addon.blender.scene.light_store import stored_light
    sides = {}
    for method, files in exports.items():
        bpy.ops.wm.open_mainfile(filepath=files["blend"], load_ui=False)
        sides[method] = {"light": stored_light(bpy.context.scene),
                         "objects": {name: blender_elements(bpy.data.objects[name]) for name in SCENE_OBJECTS}}
    bpy.ops.wm.read_homefile(use_empty=True)
    _BUILT["sides"] = sides
    return sides


def codec_from_extras(extras):
    """shprt's Codec (core/codec/compression.py) rebuilt from a glTF mesh's extras.shprt alone.

    The extras name one uniform kind for the mesh; a coefficient with scale 0 and more than
    one distinct level is a Lloyd-Max table (nearest level). Mid-rise and mid-tread encode by
    the same arithmetic, floor((x - bias) / scale + 1/2) clamped, so the kind of a uniform
    coefficient of the automatic method (not in the extras) does not change its codes.
    """
    from shprt_addon.core.codec.compression import codec_from_metadata
    kind = extras.get("quantizer") or "midrise"
    kinds = ["lloyd-max" if scale == 0 and len(set(levels)) > 1 else kind
             for scale, levels in zip(extras["scale"], extras["levels"])]
    return codec_from_metadata({"method": extras["method"], "bits": extras["bits"], "levels": extras["levels"],
                                "quantizers": kinds, "bias": extras["bias"], "step": extras["scale"]})


def glb_mesh_data(glb, name):
    """The glb's per-vertex data of one mesh: positions, normals, transfer (float32), code bytes, extras."""
    extras = glb.shprt_extras(name)
    return {"positions": glb.attribute(name, "POSITION").astype(np.float64),
            "normals": glb.attribute(name, "NORMAL").astype(np.float64),
            "transfer": glb.float_transfer(name, extras["bands"] ** 2),
            "code_bytes": glb.code_bytes(name), "extras": extras}


# ----------------------------------------------------------------------------- the Khronos validator

#: Pinned: a new validator release may add checks; update deliberately.
VALIDATOR_VERSION = "2.0.0-dev.3.10"
#: Outside the repository's files; one install serves every session on this machine.
NODE_CACHE = os.environ.get("SHPRT_NODE_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "shprt-node"))

VALIDATE_JS = r"""
// node validate.js MODULE_DIR FILE... : one JSON object {file: issue counts and messages}.
const validator = require(process.argv[2]);
const fs = require('fs');
(async () => {
  const out = {};
  for (const file of process.argv.slice(3)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), {maxIssues: 200});
    const issues = report.issues;
    out[file] = {numErrors: issues.numErrors, numWarnings: issues.numWarnings, numInfos: issues.numInfos,
                 numHints: issues.numHints, validatorVersion: report.validatorVersion,
                 messages: issues.messages.map(m => [m.severity, m.code, m.pointer || '', m.message])};
  }
  process.stdout.write(JSON.stringify(out));
})().catch(e => { console.error(String(e && e.stack || e)); process.exit(1); });
"""


def install_validator():
    """The gltf-validator module folder, installed with npm into NODE_CACHE if not there yet.

    Installs into a fresh temporary folder and renames it into place, so an
    interrupted install is never mistaken for a finished one.
    """
    target = os.path.join(NODE_CACHE, f"gltf-validator-{VALIDATOR_VERSION}")
    module = os.path.join(target, "node_modules", "gltf-validator")
    if os.path.isfile(os.path.join(module, "package.json")):
        return module
    npm = shutil.which("npm")
    assert npm, "node is installed but npm is not: cannot install gltf-validator"
    os.makedirs(NODE_CACHE, exist_ok=True)
    staging = tempfile.mkdtemp(prefix="install-", dir=NODE_CACHE)
    try:
        with open(os.path.join(staging, "package.json"), "w") as f:
            json.dump({"name": "shprt-test-tools", "private": True}, f)
        done = subprocess.run([npm, "install", "--no-save", "--no-audit", "--no-fund", "--loglevel=error",
                               f"gltf-validator@{VALIDATOR_VERSION}"], cwd=staging, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, f"npm install gltf-validator@{VALIDATOR_VERSION} failed: {done.stderr[-2000:]}"
        try:
            os.rename(staging, target)
        except OSError:
            if not os.path.isdir(module):       # another process installed it meanwhile: use theirs
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return module


def validate(module, paths, script_folder):
    """{path: report dict} from the Khronos validator run by node on each file."""
    script = os.path.join(script_folder, "validate.js")
    with open(script, "w") as f:
        f.write(VALIDATE_JS)
    done = subprocess.run(["node", script, module, *map(str, paths)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


def enable_shprt_addon():
    """shprt enabled as an add-on in this process, so that Blender's glTF exporter calls its hooks
    (docs/NOTES-blender.md: a bare register() is not enough); returns its preferences entry."""
    import addon_utils
    import bpy
    if "shprt_addon" not in bpy.context.preferences.addons:
        addon_utils.enable("shprt_addon", default_set=True)
    assert "shprt_addon" in bpy.context.preferences.addons
    return bpy.context.preferences.addons["shprt_addon"]


def export_gltf(path, **options):
    """bpy.ops.export_scene.gltf with the CLI's options (attributes, apply, extras) plus ``options``."""
    import bpy
    settings = dict(filepath=str(path), export_format='GLB', export_attributes=True, export_apply=True,
                    export_extras=True)
    settings.update(options)
    return bpy.ops.export_scene.gltf(**settings)


def shprt_helpers_left():
    """[(mesh, attribute)] of every attribute named _SHPRT_* on any mesh of the open file."""
    import bpy
    return [(m.name, a.name) for m in bpy.data.meshes for a in m.attributes if a.name.startswith("_SHPRT_")]


def validator_folder():
    """The Khronos glTF-Validator's module folder (installed once); skips when node is absent."""
    if shutil.which("node") is None:
        pytest.skip("node is not installed: the Khronos glTF-Validator (npm gltf-validator) runs on node")
    if "validator" not in _BUILT:
        _BUILT["validator"] = install_validator()
    return _BUILT["validator"]


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "make-scene":
        make_scene(sys.argv[2])
    else:
        sys.exit("usage: gltf_files.py make-scene OUT.blend")

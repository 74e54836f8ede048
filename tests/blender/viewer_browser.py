"""Helpers for the viewer's browser tests (tests/blender/test_viewer_*.py).

- Chromium: Debian's ``chromium`` package at /usr/bin/chromium, installed with apt-get when it
  is missing and we are root (SHPRT_NO_APT=1 forbids that); the tests skip, saying why, only
  when it cannot be installed. Driven by playwright-core from viewer/node_modules (never
  ``npx playwright install``), with docs/NOTES-web.md's flags (tests/web/drive.mjs).
- viewer/node_modules: ``npm ci`` in viewer/ when the installed three / playwright-core are not
  the lockfile's.
- A local HTTP server of the repository root (the viewer fetches ../shprt_addon/shaders/),
  with the session's files under /_data/.
- The sample scene baked and exported with every method, as the README's commands do.
- An independent numpy reading of a glb's per-vertex E / pi (gltf_files' GLB reader and
  MSB-first decoder, not shprt's code).

Run as a script, ``python viewer_browser.py export-with-camera BAKED.blend OUT.glb`` exports a
baked .blend through Blender's glTF exporter with shprt's hooks and the scene camera.
"""

import base64
import functools
import http.server
import json
import math
import os
import shutil
import subprocess
import sys
import struct
import threading
import time
import zlib

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
VIEWER = os.path.join(REPO, "viewer")
DRIVER = os.path.join(REPO, "tests", "web", "drive.mjs")
SAMPLE = os.path.join(REPO, "sample_scenes", "shprt_sample.blend")
CHROMIUM = "/usr/bin/chromium"
APT_TIMEOUT = 900
#: The methods of the bake CLI, as the viewer tests export them (auto with a 48-bit budget).
METHODS = ("float", "M1", "M2", "M3", "M4", "auto48")
#: Rays per vertex of the test bakes: the values only have to be a real bake's, not converged.
RAYS = 64
PREVIEW_WIDTH = 640
#: The bake saved as a .blend, exported again with the camera and rendered by Cycles.
CAMERA_METHOD = "M2"

_BUILT = {}


# ----------------------------------------------------------------------------- Chromium, node modules

def ensure_chromium():
    """/usr/bin/chromium, installed by apt-get if needed; pytest.skip with the reason if it cannot be."""
    from system_packages import ensure_system_tool     # tests/, on sys.path under pytest (not as a script)
    return ensure_system_tool(CHROMIUM, lambda: CHROMIUM if os.path.exists(CHROMIUM) else None, "chromium",
                              APT_TIMEOUT)


def _locked_versions():
    with open(os.path.join(VIEWER, "package-lock.json"), encoding="utf-8") as f:
        lock = json.load(f)
    return {path[len("node_modules/"):]: entry["version"] for path, entry in lock["packages"].items()
            if path.count("node_modules/") == 1 and path.startswith("node_modules/")}


def _installed_version(name):
    try:
        with open(os.path.join(VIEWER, "node_modules", name, "package.json"), encoding="utf-8") as f:
            return json.load(f)["version"]
    except (OSError, ValueError, KeyError):
        return None


def ensure_node_modules():
    """viewer/node_modules as the lockfile pins it (npm ci when it is not); skips without node/npm."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node and npm are needed to drive Chromium (playwright-core) and to install three")
    locked = _locked_versions()
    if any(_installed_version(name) != version for name, version in locked.items()):
        done = subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"], cwd=VIEWER,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"npm ci in viewer/ failed: {done.stderr[-2000:]}"
    for name, version in locked.items():
        assert _installed_version(name) == version, (name, version, _installed_version(name))
    return os.path.join(VIEWER, "node_modules")


# ----------------------------------------------------------------------------- HTTP server

class _Handler(http.server.SimpleHTTPRequestHandler):
    """The repository root, and DATA_DIR under /_data/ (the session's glbs, light files)."""

    data_dir = None

    def translate_path(self, path):
        clean = path.split("?", 1)[0].split("#", 1)[0]
        if clean.startswith("/_data/") and self.data_dir:
            return os.path.join(self.data_dir, *[p for p in clean[len("/_data/"):].split("/") if p not in ("", ".", "..")])
        return super().translate_path(path)

    def end_headers(self):
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, *args):
        pass


def start_server(data_dir):
    """(base URL, server) of a threaded HTTP server on a free port of 127.0.0.1."""
    handler = functools.partial(type("Handler", (_Handler,), {"data_dir": data_dir}), directory=REPO)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return f"http://127.0.0.1:{server.server_address[1]}", server


def run_browser(base, tasks, folder, executable=CHROMIUM, timeout=600):
    """Run tasks (see tests/web/drive.mjs) in one Chromium; returns (results, seconds of the node run)."""
    job = os.path.join(folder, f"job-{time.monotonic_ns()}.json")
    out = job.replace("job-", "out-")
    with open(job, "w") as f:
        json.dump({"base": base, "executable": executable, "tasks": tasks}, f)
    start = time.perf_counter()
    done = subprocess.run(["node", DRIVER, job, out, os.path.join(VIEWER, "node_modules")],
                          capture_output=True, text=True, timeout=timeout)
    seconds = time.perf_counter() - start
    assert done.returncode == 0, f"drive.mjs failed: {done.stdout[-2000:]} {done.stderr[-3000:]}"
    with open(out) as f:
        return json.load(f)["results"], seconds


def probe_values(result_mesh):
    """(count, 3) float32 E / pi read back for one mesh, and (count,) its alpha (1 where drawn)."""
    rgba = np.frombuffer(base64.b64decode(result_mesh["rgba"]), dtype="<f4").reshape(-1, 4)
    return rgba[:, :3], rgba[:, 3]


# ----------------------------------------------------------------------------- the sample's exports

def run_checked(args, timeout=300):
    done = subprocess.run([sys.executable, *map(str, args)], cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, (args, done.stdout[-3000:], done.stderr[-3000:])
    return done


def sample_exports(folder):
    """{method: glb path}: the sample scene baked with every method by ``python -m shprt_addon bake
    --method M [--budget 48] --gltf`` (once per session); the M2 bake is also saved as a .blend, for
    :func:`camera_export` (its glb then holds both the float transfer and M2's codes)."""
    if "exports" in _BUILT:
        return _BUILT["exports"]
    os.makedirs(folder, exist_ok=True)
    out = {}
    for method in METHODS:
        glb = os.path.join(folder, f"sample_{method}.glb")
        args = ["-m", "shprt_addon", "bake", SAMPLE, "--rays", RAYS, "--gltf", glb]
        args += ["--method", "auto", "--budget", "48"] if method.startswith("auto") else ["--method", method]
        if method == CAMERA_METHOD:
            args += ["--save", os.path.join(folder, f"sample_{CAMERA_METHOD}.blend")]
        run_checked(args)
        out[method] = glb
    _BUILT["exports"] = out
    return out


#: Bakes with fewer bands: a fixed method's first fields only (the viewer generates their decoders).
FEWER_BANDS = {"M2_bands2": ["--method", "M2", "--bands", "2"], "M4_bands1": ["--method", "M4", "--bands", "1"]}


def fewer_band_exports(folder):
    """{name: glb path} of the sample scene baked as FEWER_BANDS says (once per session)."""
    if "fewer" not in _BUILT:
        os.makedirs(folder, exist_ok=True)
        out = {}
        for name, options in FEWER_BANDS.items():
            out[name] = os.path.join(folder, f"sample_{name}.glb")
            run_checked(["-m", "shprt_addon", "bake", SAMPLE, "--rays", RAYS, "--gltf", out[name], *options])
        _BUILT["fewer"] = out
    return _BUILT["fewer"]


def camera_export(folder, exports):
    """(glb with the scene camera, Cycles render of the preview material from that camera)."""
    if "camera" in _BUILT:
        return _BUILT["camera"]
    blend = os.path.join(folder, f"sample_{CAMERA_METHOD}.blend")
    glb = os.path.join(folder, "sample_camera.glb")
    png = os.path.join(folder, "cycles_preview.png")
    run_checked([os.path.abspath(__file__), "export-with-camera", blend, glb])
    run_checked(["-m", "shprt_addon", "render-preview", blend, "--out", png, "--standard-view",
                 "--width", PREVIEW_WIDTH])
    _BUILT["camera"] = (glb, png)
    return _BUILT["camera"]


def plain_export(folder):
    """The unbaked sample scene exported by Blender's glTF exporter (with its camera): a glb without shprt data."""
    glb = os.path.join(folder, "sample_plain.glb")
    if not os.path.exists(glb):
        run_checked([os.path.abspath(__file__), "export-with-camera", SAMPLE, glb])
    return glb


def write_glb(path, document, binary):
    """A .glb of a JSON document and a BIN chunk (both padded to 4 bytes)."""
    text = json.dumps(document).encode("utf-8")
    text += b" " * (-len(text) % 4)
    binary = bytes(binary) + b"\0" * (-len(binary) % 4)
    with open(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(binary)))
        f.write(struct.pack("<II", len(text), 0x4E4F534A) + text)
        f.write(struct.pack("<II", len(binary), 0x004E4942) + binary)


def export_with_camera(blend, glb):
    """Export a baked .blend with shprt's hooks (the add-on enabled) and the scene's camera."""
    sys.path.insert(0, REPO)
    import bpy
    import addon_utils
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    addon_utils.enable("shprt_addon", default_set=True)
    assert "shprt_addon" in bpy.context.preferences.addons
    bpy.ops.export_scene.gltf(filepath=glb, export_format='GLB', export_attributes=True, export_apply=True,
                              export_extras=True, export_cameras=True)


# ----------------------------------------------------------------------------- PNG reading

def read_png(path):
    """(h, w, channels) uint8 of an 8-bit, non-interlaced greyscale, RGB or RGBA PNG (no PIL needed)."""
    with open(path, "rb") as f:
        return png_bytes_rgba(f.read(), path)


def png_bytes_rgba(data, path="PNG"):
    """(h, w, channels) uint8 of the bytes of an 8-bit, non-interlaced greyscale, RGB or RGBA PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    at, chunks, header = 8, [], None
    while at < len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            chunks.append(body)
        at += 12 + length
    width, height, depth, colour, _, _, interlace = header
    channels = {0: 1, 2: 3, 6: 4}.get(colour)
    assert depth == 8 and channels and not interlace, f"{path}: depth {depth}, colour type {colour}, interlace {interlace}"
    stride = width * channels
    raw = zlib.decompress(b"".join(chunks))
    out = bytearray(height * stride)
    previous = bytes(stride)
    for y in range(height):
        kind, line = raw[y * (stride + 1)], raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)]
        row = bytearray(line)
        if kind == 2:
            row = bytearray((v + u) & 255 for v, u in zip(line, previous))
        elif kind in (1, 3, 4):                 # Sub, Average, Paeth: each byte needs its left neighbour's result
            for x in range(stride):
                a = row[x - channels] if x >= channels else 0
                b = previous[x]
                if kind == 1:
                    predicted = a
                elif kind == 3:
                    predicted = (a + b) >> 1
                else:
                    c = previous[x - channels] if x >= channels else 0
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    predicted = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                row[x] = (row[x] + predicted) & 255
        out[y * stride:(y + 1) * stride] = row
        previous = row
    return np.frombuffer(bytes(out), dtype=np.uint8).reshape(height, width, channels)


# ----------------------------------------------------------------------------- the numpy side

def primitive_attribute(glb, mesh, primitive, name):
    """One attribute of meshes[mesh].primitives[primitive], through gltf_files' reader."""
    return glb.accessor(glb.json["meshes"][mesh]["primitives"][primitive]["attributes"][name])


def expected_radiance(glb, mesh, primitive, mode="decoded", light=None):
    """(count, 3) float64 max(E, 0) / pi per vertex and (count, 3) the scale of its float32 rounding,
    sum_k |L_k| m_k / pi, from the glb alone: t from the levels (decoded) or _SHPRT_T* (float);
    m_k = |t_k|, or |bias_k| + step_k p_k for a uniform field (what a GPU adds up). ``light``:
    (k, 3) rows to shade with instead of the scene's (a mesh's own extras.shprt_light)."""
    from gltf_files import decode_by_levels, unpack_fields_msb_first
    extras = glb.json["meshes"][mesh]["extras"]["shprt"]
    light = glb.scene_light() if light is None else np.asarray(light, dtype=np.float64)
    k = min(extras["bands"] ** 2, 9)
    if mode == "decoded" and extras["method"] != "float":
        attributes = glb.json["meshes"][mesh]["primitives"][primitive]["attributes"]
        columns = [glb.accessor(attributes[f"_SHPRT_Q{j}"]) for j in range(3) if f"_SHPRT_Q{j}" in attributes]
        fields = unpack_fields_msb_first(np.concatenate(columns, axis=1), extras["bits"])
        transfer = decode_by_levels(fields, extras["levels"])
        # A uniform field decodes as bias + step * p in float32: its rounding is relative to
        # |bias| + step * p, not to the level (which can be near 0 between the two).
        scale = np.asarray(extras["scale"], dtype=np.float64)
        magnitude = np.where(scale > 0, np.abs(np.asarray(extras["bias"], dtype=np.float64)) + scale * fields,
                             np.abs(transfer))
    else:
        columns = [primitive_attribute(glb, mesh, primitive, f"_SHPRT_T{j}") for j in range(-(-k // 3))]
        transfer = np.concatenate(columns, axis=1)[:, :k].astype(np.float64)
        magnitude = np.abs(transfer)
    terms = transfer[:, :, None] * light[None, :k, :]
    # The shaders clamp E at 0 per channel (a ringing light can make a shadowed point's sum negative).
    return (np.maximum(terms.sum(axis=1), 0.0) / math.pi,
            (magnitude[:, :, None] * np.abs(light[None, :k, :])).sum(axis=1) / math.pi)


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "export-with-camera":
        export_with_camera(sys.argv[2], sys.argv[3])
    else:
        sys.exit("usage: viewer_browser.py export-with-camera BAKED.blend OUT.glb")

"""Helpers for the bake tests: small scenes, attribute read-back, the bake and the CLI.

Imported by tests/blender/test_bake_*.py (pytest puts this folder on sys.path); the
tests take their clean state from conftest.py's ``scene`` fixture.
Every scene here is tiny (a few hundred vertices) so that a bake takes well
under a second on two cores.
"""

import json
import math
import os
import subprocess
import sys

import bpy  # before bmesh, which is bpy's

import bmesh
import numpy as np
from mathutils import Matrix

from shprt_addon.blender.scene.attributes import AO_NAME, METADATA_KEY, transfer_attribute_names
from shprt_addon.blender.bake.bake_job import bake_objects
from shprt_addon.blender.scene.cycles_settings import configure_cycles
from shprt_addon.core.sh.convolution import clamped_cosine_coefficients
from shprt_addon.core.bake.transfer import TransferSettings

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

#: pi * Y00 = sqrt(pi) / 2, spelled as docs/INTERFACE.md spells it: AO = T0 / 0.886227.
AO_DIVISOR = 0.886227

#: T0 of an unoccluded point: A_0 Y_00 = pi * 0.282095 = sqrt(pi) / 2.
T0_OPEN = math.sqrt(math.pi) / 2.0


# --------------------------------------------------------------------------- Blender state

def reset_blender():
    """An empty file (no objects, no world), for module-scoped set-ups; tests use conftest's ``scene``."""
    bpy.ops.wm.read_homefile(use_empty=True)
    return bpy.context.scene


# --------------------------------------------------------------------------- meshes

def _object_from_bmesh(bm, name, scene, smooth):
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    if smooth:
        mesh.shade_smooth()
    else:
        mesh.shade_flat()
    obj = bpy.data.objects.new(name, mesh)
    (scene.collection if scene is not None else bpy.context.scene.collection).objects.link(obj)
    return obj


def grid(scene, name="grid", segments=16, size=2.0, location=(0, 0, 0), smooth=False):
    """A flat, upward-facing (+Z) square of side ``size`` with (segments + 1)^2 vertices."""
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=segments, y_segments=segments, size=size / 2,
                          matrix=Matrix.Translation(location))
    return _object_from_bmesh(bm, name, scene, smooth)


def cube(scene, name="cube", size=1.0, location=(0, 0, 0), smooth=False, inward=False):
    """A closed cube of 8 vertices (flat-shaded: its corners split 3 ways, CORNER domain)."""
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=size, matrix=Matrix.Translation(location))
    if inward:
        bmesh.ops.reverse_faces(bm, faces=bm.faces[:])
    return _object_from_bmesh(bm, name, scene, smooth)


def uv_sphere(scene, name="sphere", segments=16, rings=8, radius=0.5, location=(0, 0, 0), smooth=True):
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=radius,
                              matrix=Matrix.Translation(location))
    return _object_from_bmesh(bm, name, scene, smooth)


def mesh_object(scene, name, vertices, faces, edges=(), smooth=False):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(map(float, v)) for v in vertices], list(edges), [tuple(f) for f in faces])
    mesh.update()
    if smooth:
        mesh.shade_smooth()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def collection(scene, name, objects=()):
    """A child collection of the scene holding ``objects`` (linked there too)."""
    coll = bpy.data.collections.new(name)
    scene.collection.children.link(coll)
    for obj in objects:
        coll.objects.link(obj)
    return coll


# --------------------------------------------------------------------------- reading back

def attribute_array(mesh, name):
    """(elements, 4) float32 RGBA of a FLOAT_COLOR attribute."""
    attribute = mesh.attributes[name]
    out = np.empty(len(attribute.data) * 4, dtype=np.float32)
    attribute.data.foreach_get("color", out)
    return out.reshape(-1, 4)


def transfer_of(mesh, bands=3):
    """(elements, bands**2) float32 transfer read from SHPRT_T0 ...: coefficient 3j+c is T{j}[c]."""
    columns = [attribute_array(mesh, name)[:, :3] for name in transfer_attribute_names(bands)]
    return np.concatenate(columns, axis=1)[:, :bands * bands]


def vertex_positions_world(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    m = np.array(obj.matrix_world, dtype=np.float64)
    return co.reshape(-1, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3]


def corner_vertices(mesh):
    out = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", out)
    return out


#: How to read each attribute data type in bulk: (field, components, numpy dtype).
_READERS = {
    'FLOAT': ("value", 1, np.float32), 'INT': ("value", 1, np.int32), 'INT8': ("value", 1, np.int32),
    'BOOLEAN': ("value", 1, bool), 'FLOAT_VECTOR': ("vector", 3, np.float32),
    'FLOAT2': ("vector", 2, np.float32), 'FLOAT_COLOR': ("color", 4, np.float32),
    'BYTE_COLOR': ("color", 4, np.float32), 'QUATERNION': ("value", 4, np.float32),
    'INT32_2D': ("value", 2, np.int32),
}


def snapshot(mesh):
    """Everything a bake may touch on a mesh, exactly: attributes (bytes), metadata, active names."""
    attributes = {}
    for attribute in mesh.attributes:
        field, width, dtype = _READERS[attribute.data_type]
        buf = np.empty(len(attribute.data) * width, dtype=dtype)
        if len(buf):
            attribute.data.foreach_get(field, buf)
        attributes[attribute.name] = (attribute.domain, attribute.data_type, buf.tobytes())
    metadata = mesh[METADATA_KEY].to_dict() if METADATA_KEY in mesh else None
    colors = mesh.color_attributes
    return {"attributes": attributes, "metadata": metadata, "active": colors.active_color_name,
            "default": colors.default_color_name, "vertices": len(mesh.vertices)}


def expected_open_transfer(normals, bands=3):
    """A_l Y_lm(n): the transfer of a point that nothing occludes."""
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
    return clamped_cosine_coefficients(n / np.linalg.norm(n, axis=1, keepdims=True), bands)


# --------------------------------------------------------------------------- baking

def bake(objects, bands=3, rays=64, seed=0, sampler="fibonacci", occluders=None, **kwargs):
    """bake_objects on the current depsgraph with small settings; returns the BakeResult."""
    settings = TransferSettings(bands=bands, rays=rays, seed=seed, sampler=sampler)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return bake_objects(list(objects), depsgraph, settings, occluders, **kwargs)


def save_blend(path):
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return str(path)


class CliResult:
    def __init__(self, completed):
        self.returncode = completed.returncode
        self.stdout = completed.stdout
        self.stderr = completed.stderr
        # Progress lines ('shprt: progress: ...', one per stage when stderr is not a terminal) come
        # before an error from a later stage; the error is still the one line that says what went wrong.
        self.progress = [line for line in completed.stderr.splitlines() if line.startswith("shprt: progress:")]
        self.shprt_lines = [line for line in completed.stderr.splitlines()
                            if line.startswith("shprt:") and line not in self.progress]
        self.errors = [line for line in self.shprt_lines if line.startswith("shprt: error:")]

    def __repr__(self):
        return f"CliResult(rc={self.returncode}, stderr={self.stderr[-2000:]!r})"


def run_cli(*args, timeout=120):
    """``python -m shprt_addon ARGS`` in a fresh process (bpy imports once per process)."""
    completed = subprocess.run([sys.executable, "-m", "shprt_addon", *map(str, args)], cwd=REPO,
                               capture_output=True, text=True, timeout=timeout)
    return CliResult(completed)


def read_json(path):
    with open(path) as f:
        return json.load(f)


def assert_one_error_line(result, *names, before_work=False):
    """Exit 2, one 'shprt: error:' line (and no other shprt line) naming every one of ``names``, no
    traceback; ``before_work``: and no stage had begun (no progress line)."""
    assert result.returncode == 2, result
    assert len(result.errors) == 1 and len(result.shprt_lines) == 1, result
    if before_work:
        assert result.progress == [], result.progress
    assert "Traceback" not in result.stderr, result
    for name in names:
        assert str(name) in result.errors[0], (name, result.errors[0])


def small_scene_blend(scene, path, camera=True):
    """A 5 x 5 grid and a cube above it in a constant world (and a camera), saved to ``path``: a bake of
    milliseconds for the command-line tests. Returns the path."""
    from world_scenes import constant_world
    grid(scene, "ground", segments=4)
    cube(scene, "box", size=0.5, location=(0, 0, 0.6))
    constant_world(scene, (0.5, 0.5, 0.5))
    if camera:
        view = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
        view.location, view.rotation_euler = (0, -4, 3), (0.9, 0, 0)
        scene.collection.objects.link(view)
        scene.camera = view
    return save_blend(path)


def render_exact_exr(scene, path, width, height):
    """(height, width, 4) float32 pixels (row 0 at the bottom) of a 1-sample Cycles render of the
    scene's camera into a 32-bit EXR at ``path``: a box filter too narrow to blend pixels and the
    Standard view, so that an emission shader's value comes back as it was computed."""
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = width, height, 100
    configure_cycles(scene, 1)
    scene.cycles.pixel_filter_type = 'BOX'
    scene.cycles.filter_width = 0.01
    scene.view_settings.view_transform = 'Standard'
    render.image_settings.file_format = 'OPEN_EXR'
    render.image_settings.color_depth = '32'
    render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(path), check_existing=False)
    pixels = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels.reshape(height, width, 4)

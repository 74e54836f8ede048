"""Embree's triangle buffers filled by one copy each, not element by element. No bpy use.

embreex's ``TriangleMesh`` takes its arrays as untyped ``np.ndarray`` and copies them
into Embree's buffers through Python indexing, one coordinate and one index at a
time: 40 ms for 36k vertices and 71k triangles, 0.5 s for a million triangles, most
of a bake's "building" stage. embreex exposes no buffer path (its only geometry
calls are ``rtcNewGeometry`` and ``rtcSetNewGeometryBuffer`` inside that loop), so
this module makes the same Embree calls itself through ctypes, on the Embree library
embreex loads, with the device and scene pointers of an ``EmbreeScene``, and fills
each buffer with one ``memmove``: 1 ms for the same mesh. Embree gets the same float32
vertices and uint32 indices either way, so every answer is the same bit for bit
(tests/core/test_embree_buffers.py holds the two paths together).

The pointers are fields of embreex's Cython objects, which Python cannot read by
name. Their places follow from embreex's declarations (rtcore_scene.pxd:
``EmbreeScene`` holds ``scene_i``, ``is_committed``, ``device`` after the object
header; rtcore.pxd: ``EmbreeDevice`` holds ``device``) and are checked before any
pointer is used: the objects' sizes must be those of that layout, the public
``is_committed`` must read back through its place, and the scene's ``device`` field
must be the very device object the scene was given. Anything else (another embreex
build, another layout) and :func:`attach_triangles` returns False without touching
Embree, and the caller copies through ``TriangleMesh`` as before. The library is looked for
only where Linux wheels keep it (``embreex.libs``, beside the package, where the extension
module loads it from, so ctypes gets the same loaded copy); on other platforms, until
checked there, the element copy is used. raytrace/packet_occlusion.py takes the same library
(for rtcOccluded8) and the same confirmed scene pointer.
"""

import ctypes
import glob
import os

import numpy as np

# Embree 4's enums (embree4/rtcore_geometry.h, rtcore_buffer.h, rtcore_common.h).
RTC_GEOMETRY_TYPE_TRIANGLE = 0
RTC_BUFFER_TYPE_INDEX = 0
RTC_BUFFER_TYPE_VERTEX = 1
RTC_FORMAT_UINT3 = 0x5003
RTC_FORMAT_FLOAT3 = 0x9003
#: Bytes per vertex in Embree's buffer: x, y, z and one float of padding (embreex's
#: ``Vertex`` struct, 16-byte loads).
VERTEX_STRIDE = 16
INDEX_STRIDE = 12

_POINTER = ctypes.sizeof(ctypes.c_void_p)
#: The object header (reference count, type) before a Cython object's first field.
_HEADER = 2 * _POINTER
#: EmbreeScene: scene_i (pointer), is_committed (int, padded to a pointer), device (object).
_SCENE_POINTER, _SCENE_COMMITTED, _SCENE_DEVICE = _HEADER, _HEADER + _POINTER, _HEADER + 2 * _POINTER
_SCENE_SIZE = _HEADER + 3 * _POINTER
#: EmbreeDevice: device (pointer).
_DEVICE_POINTER, _DEVICE_SIZE = _HEADER, _HEADER + _POINTER
#: A value ``is_committed`` never holds in embreex (0 or 1), written and read back once.
_PROBE = 0x5A17

_library = None        # the ctypes handle, or False once it cannot be had


def _embree_library():
    """ctypes.CDLL of the Embree library embreex is linked with (the wheel's embreex.libs), or None."""
    global _library
    if _library is None:
        _library = False
        try:
            import embreex
            here = os.path.dirname(os.path.abspath(embreex.__file__))
            found = sorted(glob.glob(os.path.join(here, os.pardir, "embreex.libs", "libembree4*")))
            if len(found) == 1:
                lib = ctypes.CDLL(found[0])
                vp, c_int, c_uint, c_size = ctypes.c_void_p, ctypes.c_int, ctypes.c_uint, ctypes.c_size_t
                lib.rtcNewGeometry.argtypes, lib.rtcNewGeometry.restype = [vp, c_int], vp
                lib.rtcSetNewGeometryBuffer.argtypes = [vp, c_int, c_uint, c_int, c_size, c_size]
                lib.rtcSetNewGeometryBuffer.restype = vp
                lib.rtcCommitGeometry.argtypes, lib.rtcCommitGeometry.restype = [vp], None
                lib.rtcReleaseGeometry.argtypes, lib.rtcReleaseGeometry.restype = [vp], None
                lib.rtcAttachGeometry.argtypes, lib.rtcAttachGeometry.restype = [vp, vp], c_uint
                _library = lib
        except (ImportError, OSError, AttributeError):
            _library = False
    return _library or None


def _field(obj, offset):
    return ctypes.c_void_p.from_address(id(obj) + offset).value


def embreex_pointers(scene, device):
    """(RTCScene, RTCDevice) addresses of an embreex EmbreeScene made with ``device``, or None.

    None unless every check of the module's docstring holds; reads only inside the two
    objects' own memory, never through a pointer.
    """
    if type(scene).__basicsize__ != _SCENE_SIZE or type(device).__basicsize__ != _DEVICE_SIZE:
        return None
    if _field(scene, _SCENE_DEVICE) != id(device):
        return None
    committed = scene.is_committed
    scene.is_committed = _PROBE
    try:
        readable = ctypes.c_int.from_address(id(scene) + _SCENE_COMMITTED).value == _PROBE
    finally:
        scene.is_committed = committed
    if not readable:
        return None
    scene_pointer, device_pointer = _field(scene, _SCENE_POINTER), _field(device, _DEVICE_POINTER)
    if not scene_pointer or not device_pointer:
        return None
    return scene_pointer, device_pointer


def attach_triangles(scene, device, vertices, triangles):
    """Add one triangle geometry to an uncommitted embreex ``scene`` (made with ``device``); True if done.

    vertices : (v, 3) float32; triangles : (t, 3) int32 indices into them (checked by
    TriangleScene). False (nothing attached) where the library or the layout cannot be
    confirmed: the caller then uses embreex's TriangleMesh.
    """
    lib = _embree_library()
    pointers = embreex_pointers(scene, device) if lib is not None else None
    if pointers is None:
        return False
    scene_pointer, device_pointer = pointers
    vertices = np.asarray(vertices, dtype=np.float32).reshape(-1, 3)
    padded = np.zeros((vertices.shape[0], VERTEX_STRIDE // 4), dtype=np.float32)
    padded[:, :3] = vertices
    indices = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)
    geometry = lib.rtcNewGeometry(device_pointer, RTC_GEOMETRY_TYPE_TRIANGLE)
    if not geometry:
        return False
    try:
        vertex_buffer = lib.rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                    VERTEX_STRIDE, vertices.shape[0])
        index_buffer = lib.rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                   INDEX_STRIDE, indices.shape[0])
        if not vertex_buffer or not index_buffer:
            return False
        ctypes.memmove(vertex_buffer, padded.ctypes.data, padded.nbytes)
        ctypes.memmove(index_buffer, indices.ctypes.data, indices.nbytes)
        lib.rtcCommitGeometry(geometry)
        lib.rtcAttachGeometry(scene_pointer, geometry)
    finally:
        lib.rtcReleaseGeometry(geometry)      # the scene holds its own reference once attached
    return True

"""Embree's 8-wide packet queries (rtcOccluded8, rtcIntersect8) through a small compiled loop. No bpy use.

embreex answers ``query='OCCLUDED'`` and ``query='INTERSECT'`` one ray at a time (rtcOccluded1,
rtcIntersect1 in a Cython loop) and has no packet call. The bake's rays of one point are
consecutive and share their origin, so eight consecutive rays are a coherent packet;
native/occlusion_packets.c packs them into Embree's RTCRay8 (RTCRayHit8) and calls rtcOccluded8
(rtcIntersect8), which answers the same rays bit for bit in less time (docs/NOTES-bake.md,
"A compiled packet loop", has the measurements).

The C file needs no Embree header: it takes the addresses of rtcOccluded8 and rtcIntersect8 from
the libembree4 embreex loads (embree_buffers._embree_library) and the RTCScene pointer read from
embreex's EmbreeScene with embree_buffers' layout checks. The library is built by ``make native``
(and into the linux-x64 zip by tools/build_extension.py); it is optional. :func:`packet_loop`
returns None, and EmbreeOccluder keeps embreex's own loop, unless all of these hold: the platform
is Linux, the compiled file exists beside its source and loads with both its functions, Embree's
library has rtcOccluded8 and rtcIntersect8, and (per scene, :func:`scene_pointer`) the scene's
pointers are confirmed.

ctypes.CDLL releases the GIL for the call's duration, so the bake's worker threads trace at
the same time.
"""

import ctypes
import os
import sys

import numpy as np

from . import embree_buffers

#: The compiled loop's file, beside its source in native/ (the Makefile's ``native`` target).
LIBRARY_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "native", "libshprt_occlusion.so")
#: Rays per packet: rtcOccluded8 and rtcIntersect8, and RTCRay8's lanes in the C file.
PACKET_WIDTH = 8

_loop = None           # the PacketLoop, or False once it cannot be had


class PacketLoop:
    """The loaded C functions and the addresses of rtcOccluded8 and rtcIntersect8: one per process."""

    def __init__(self, function, occluded8, intersect_function, intersect8):
        self._function = function
        self._occluded8 = occluded8
        self._intersect_function = intersect_function
        self._intersect8 = intersect8

    def occluded(self, scene_pointer, origins, directions):
        """(m,) bool: True where the ray hits a triangle of the committed RTCScene at ``scene_pointer``.

        origins : (m, 3) float32, rows at any stride (a view of (m, 4) rows goes in uncopied).
        directions : (m, 3) float32 likewise, or (1, 3) for one direction for every ray (as embreex).
        """
        origins, directions, m, direction_stride = _rays(origins, directions)
        blocked = np.zeros(m, dtype=np.uint8)
        if m:
            self._function(self._occluded8, scene_pointer, origins.ctypes.data, origins.strides[0],
                           directions.ctypes.data, direction_stride, m, blocked.ctypes.data)
        return blocked.view(bool)

    def intersect(self, scene_pointer, origins, directions):
        """The first hit of each ray, as embreex's ``run(query='INTERSECT', output=True)`` gives it.

        origins, directions : as for :meth:`occluded`.
        Returns (primitive, u, v, normal): primitive (m,) int32, the hit triangle's primID, -1
        where the ray hit nothing; u, v (m,) float32, Embree's barycentric coordinates of the hit;
        normal (m, 3) float32, Embree's geometric normal Ng. u, v and normal are 0 on a miss.
        """
        origins, directions, m, direction_stride = _rays(origins, directions)
        primitive = np.empty(m, dtype=np.int32)
        u, v = np.empty(m, dtype=np.float32), np.empty(m, dtype=np.float32)
        normal = np.empty((m, 3), dtype=np.float32)
        if m:
            self._intersect_function(self._intersect8, scene_pointer, origins.ctypes.data, origins.strides[0],
                                     directions.ctypes.data, direction_stride, m, primitive.ctypes.data,
                                     u.ctypes.data, v.ctypes.data, normal.ctypes.data)
        return primitive, u, v, normal


def _rays(origins, directions):
    """(origins, directions, m, the directions' row stride in bytes: 0 for one direction for all) as
    both C loops take them; ValueError unless there are as many directions as origins, or one."""
    origins, directions = _rows(origins), _rows(directions)
    m = origins.shape[0]
    if directions.shape[0] not in (m, 1):
        raise ValueError(f"{m} origins but {directions.shape[0]} directions")
    return origins, directions, m, directions.strides[0] if directions.shape[0] == m else 0


def _rows(array):
    """``array`` as (m, 3) float32 whose three floats per row are contiguous (copied only if not)."""
    array = np.asarray(array, dtype=np.float32)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"rays must be (m, 3), got shape {array.shape}")
    if array.strides[1] != array.itemsize or array.strides[0] <= 0 or not array.flags.aligned:
        array = np.ascontiguousarray(array)
    return array


def packet_loop(path=LIBRARY_PATH):
    """The process's PacketLoop, or None where any condition of the module's docstring fails."""
    global _loop
    if _loop is None:
        _loop = _load(path) or False
    return _loop or None


def _load(path):
    if not sys.platform.startswith("linux") or not os.path.isfile(path):
        return None
    embree = embree_buffers._embree_library()
    if embree is None:
        return None
    try:
        occluded8 = ctypes.cast(embree.rtcOccluded8, ctypes.c_void_p).value
        intersect8 = ctypes.cast(embree.rtcIntersect8, ctypes.c_void_p).value
        library = ctypes.CDLL(path)
        function, intersect_function = library.shprt_occluded8, library.shprt_intersect8
    except (OSError, AttributeError):     # no library, or one built before shprt_intersect8
        return None
    if not occluded8 or not intersect8:
        return None
    vp, c_long = ctypes.c_void_p, ctypes.c_long
    function.argtypes = [vp, vp, vp, c_long, vp, c_long, c_long, vp]
    function.restype = None
    intersect_function.argtypes = [vp, vp, vp, c_long, vp, c_long, c_long, vp, vp, vp, vp]
    intersect_function.restype = None
    return PacketLoop(function, occluded8, intersect_function, intersect8)


def scene_pointer(scene, device):
    """The RTCScene address of an embreex EmbreeScene made with ``device``, or None if unconfirmed."""
    pointers = embree_buffers.embreex_pointers(scene, device)
    return pointers[0] if pointers else None

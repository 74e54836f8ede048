"""Embree's own scene flags of an EmbreeOccluder, read through embreex's pointers: what the tests of
the traversal setting (raytrace/traversal.py) hold the occluder's ``traversal`` to."""

import ctypes

import pytest

from shprt_addon.raytrace import embree_buffers

#: Embree 4's RTC_SCENE_FLAG_ROBUST (embree4/rtcore_scene.h: 1 << 2).
RTC_SCENE_FLAG_ROBUST = 1 << 2


def scene_flags(occluder):
    """rtcGetSceneFlags of an EmbreeOccluder's scene (skips where embreex's layout is not confirmed)."""
    lib = embree_buffers._embree_library()
    pointers = embree_buffers.embreex_pointers(occluder._scene, occluder._device)
    if lib is None or pointers is None:
        pytest.skip("embreex's scene pointer cannot be read in this build")
    lib.rtcGetSceneFlags.argtypes, lib.rtcGetSceneFlags.restype = [ctypes.c_void_p], ctypes.c_int
    return lib.rtcGetSceneFlags(pointers[0])


def is_robust(occluder):
    """Whether Embree itself has the robust (watertight) flag on the occluder's scene."""
    return bool(scene_flags(occluder) & RTC_SCENE_FLAG_ROBUST)

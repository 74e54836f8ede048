"""Occlusion back ends: Embree (embreex) first, Blender's BVHTree as a slow fallback.

Every back end has the interface core/bake/transfer.py uses, written down once as the
``Protocol`` occluder.Occluder: ``name``, ``centre`` (3,) float64, ``diagonal`` and
``to_unit`` (a power of two) of its scene's bounding box, and
``occluded(origins, directions)`` taking (m, 3) float32 arrays in the frame
(x - centre) * to_unit and returning (m,) bool, True where the ray hits any triangle.
occluder.SceneOccluder is their shared set-up. Embree's shadow rays (and the first-hit
rays of ``intersect``) go eight at a time through rtcOccluded8 (rtcIntersect8) where the optional
compiled loop is built (packet_occlusion.py, native/occlusion_packets.c), else through embreex's
own loop, with the same answers. The numpy brute-force reference is in
shprt_addon/reference/brute_force_occluder.py.
"""

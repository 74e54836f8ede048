"""Fingerprints of what a bake saw, so that a later edit can be found cheaply. No bpy use.

A bake depends on three things: the baked object's own sample points, every triangle
that could cast a shadow on it (the rest of its group and the scene's occluders), and
the light it was designed for. Each gets a digest here:

- ``geometry_hash``: one object's sample points and normals (what it was baked at);
- ``group_hash``: every occluder triangle in world space, the whole group's sample
  points and the light, hashed once per bake from the arrays that were traced;
- ``inputs_hash``: the same scene described by what produces those arrays (each
  contributing instance's world matrix and its evaluated mesh's raw data), which a
  check can recompute without triangulating, transforming or choosing sample points.

Every digest is independent of the order in which parts are given (a file reloaded, or
a new object added elsewhere, may list the same instances in another order).
"""

import hashlib

import numpy as np

#: Hex digits kept of each digest: 64 bits, collisions negligible for this use.
DIGEST_DIGITS = 16


def geometry_hash(positions, normals):
    """16 hex digits hashing sample positions (n, 3) and normals (n, 3), both rounded to float32.

    A later edit or move of the object changes them, so the stored hash no longer matches.
    """
    digest = hashlib.sha1()
    digest.update(np.ascontiguousarray(positions, dtype=np.float32).tobytes())
    digest.update(np.ascontiguousarray(normals, dtype=np.float32).tobytes())
    return digest.hexdigest()[:DIGEST_DIGITS]


def array_digest(*arrays):
    """16 hex digits over arrays given as they are (dtype, shape and bytes all count)."""
    digest = hashlib.sha1()
    for array in arrays:
        a = np.ascontiguousarray(array)
        digest.update(f"{a.dtype.str}{a.shape}".encode())
        digest.update(a.data if a.size else b"")          # the buffer itself: no copy
    return digest.hexdigest()[:DIGEST_DIGITS]


def combined_digest(digests):
    """16 hex digits over a collection of digests (strings), whatever their order; repeats count."""
    digest = hashlib.sha1()
    for part in sorted(digests):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:DIGEST_DIGITS]


def light_hash(light):
    """16 hex digits of a light (bands**2, 3) rounded to float32, or '' for no light."""
    if light is None:
        return ""
    return array_digest(np.asarray(light, dtype=np.float32))


def group_hash(occluder_parts, sample_sets, light):
    """What one bake traced: occluder triangles, the group's sample points and the light.

    occluder_parts : list of (positions (v, 3), triangles (t, 3)) in world space, each
        hashed as its world triangle corners (t, 3, 3) float32, so that vertex order and
        unused vertices do not matter.
    sample_sets : list of (positions (n, 3), normals (n, 3)), one per baked object.
    light : (bands**2, 3) or None.
    """
    parts = [array_digest(np.asarray(p, dtype=np.float32)[np.asarray(t, dtype=np.int64)])
             for p, t in occluder_parts]
    samples = [geometry_hash(p, n) for p, n in sample_sets]
    return combined_digest([f"o{d}" for d in parts] + [f"s{d}" for d in samples] + [f"l{light_hash(light)}"])

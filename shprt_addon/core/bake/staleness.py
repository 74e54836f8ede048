"""Fingerprints of what a bake saw, so that a later edit can be found cheaply. No bpy use."""

import hashlib

import numpy as np


def geometry_hash(positions, normals):
    """16 hex digits hashing sample positions (n, 3) and normals (n, 3), both rounded to float32.

    A later edit or move of the object changes them, so the stored hash no longer matches.
    """
    digest = hashlib.sha1()
    digest.update(np.ascontiguousarray(positions, dtype=np.float32).tobytes())
    digest.update(np.ascontiguousarray(normals, dtype=np.float32).tobytes())
    return digest.hexdigest()[:16]

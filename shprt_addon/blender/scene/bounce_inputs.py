"""What the bounce gather reads from the scene: every part's points, its corners' points, its albedo.

core/bake/bounces.py needs vertex transfer on every triangle of the ray scene and the
albedo where a ray hits. read_bake_inputs calls :func:`part_reader`'s callable for each
part while its mesh exists; :func:`gather_inputs` joins the parts into the core's
GatherPoints and SurfaceAlbedo, in the ray scene's triangle order.
"""

import numpy as np

from ...core.bake.bounces import GatherPoints, SurfaceAlbedo
from .bake_inputs import sample_points_of
from .materials import own_materials, merge_part_albedo, read_part_albedo


class PartSurface:
    """One part: samples (SamplePoints; a baked object's own), corner_points (t, 3) int64 into
    them (-1: none), albedo (materials.PartAlbedo)."""

    def __init__(self, samples, corner_points, albedo):
        self.samples, self.corner_points, self.albedo = samples, corner_points, albedo


def corner_points_of(samples, arrays):
    """(t, 3) int64: the sample point of each corner of each loop triangle (-1 where none)."""
    elements = arrays.triangles if samples.domain == "POINT" else arrays.triangle_corners
    return samples.element_to_point[elements]


def part_reader(notes, override=None):
    """A read_bake_inputs ``on_part`` callable returning a PartSurface per part.

    A baked object's part comes with its own sample points (so the gather's direct
    transfer of it is the shadow bake's, bit for bit); an occluder's are chosen here.
    notes : list for the material notes (each once). override : optional (3,) albedo.
    """
    cache, said = {}, set()

    def read(name, obj, mesh, arrays, samples=None):
        mesh.calc_loop_triangles()
        if samples is None:
            samples = sample_points_of(arrays)
        part_notes = []
        albedo = read_part_albedo(mesh, own_materials(obj), arrays.triangle_corners,
                                  part_notes, override, cache)
        for note in part_notes:
            if note not in said:
                said.add(note)
                notes.append(note)
        return PartSurface(samples, corner_points_of(samples, arrays), albedo)

    return read


def kept_rows(triangles, kept):
    """(t,) bool: which rows of ``triangles`` (t, 3) survive in ``kept`` (a subsequence of them)."""
    if kept.shape[0] == triangles.shape[0]:
        return np.ones(triangles.shape[0], dtype=bool)
    row = np.dtype((np.void, 3 * 8))
    a = np.ascontiguousarray(triangles.astype(np.int64)).view(row).ravel()
    b = np.ascontiguousarray(kept.astype(np.int64)).view(row).ravel()
    return np.isin(a, b)


def gather_inputs(parts, keep):
    """(GatherPoints, SurfaceAlbedo, target count) from PartSurfaces (targets first) and the
    (t,) bool mask of merged triangles the ray scene kept."""
    positions, normals, corners, geometry, offset = [], [], [], {}, 0
    names = ("spacing", "inward", "face_normals")
    have = {n: all(getattr(p.samples, n, None) is not None for p in parts) for n in names}
    for p in parts:
        s = p.samples
        positions.append(s.positions)
        normals.append(s.normals)
        corners.append(np.where(p.corner_points >= 0, p.corner_points + offset, -1))
        for n in names:
            if have[n]:
                geometry.setdefault(n, []).append(getattr(s, n))
        offset += s.positions.shape[0]
    geometry = {n: np.concatenate(v) for n, v in geometry.items()}
    points = GatherPoints(np.concatenate(positions), np.concatenate(normals), np.concatenate(corners)[keep],
                          geometry)
    corner_albedo, texture_index, corner_uvs, textures = merge_part_albedo([p.albedo for p in parts])
    albedo = SurfaceAlbedo(corner_albedo[keep], texture_index[keep],
                           None if corner_uvs is None else corner_uvs[keep], textures)
    return points, albedo

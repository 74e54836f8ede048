"""From texel samples to the points a bake traces, and back to one value per texel. No bpy use.

A sample's position is its triangle's corner positions interpolated with its
barycentrics, its normal the corner (shading) normals interpolated and normalised,
as Cycles interpolates a smooth normal; where a tangent-space normal map is given,
the normal is perturbed as Blender's Normal Map node does (normal_maps.py).

Random numbers: each sample hashes (seed, its global index), and that index is
``texel_index_base(target) + flat texel index * MAX_TEXEL_SAMPLES + sample number``:
a function of the texel alone, so the rows a tile holds, the blocks of the trace and
the threads change no bit, and the range sits far above any vertex bake's indices
(< 2^40 points), so a texel never draws a vertex's numbers.
"""

import numpy as np

from .coverage import MAX_TEXEL_SAMPLES

#: Texel indices of the bake's object number j start at (j + 1) * 2^TEXEL_INDEX_BITS: a
#: 65535^2 map at MAX_TEXEL_SAMPLES (2^6) samples needs under 2^38, vertex bakes count from 0.
TEXEL_INDEX_BITS = 40


def texel_index_base(target_number):
    return (int(target_number) + 1) << TEXEL_INDEX_BITS


def sample_indices(tile, target_number):
    """(m,) int64 global random-number indices of a tile's samples."""
    return texel_index_base(target_number) + tile.sample_texel * MAX_TEXEL_SAMPLES + tile.sample_number


def interpolate(corner_values, triangle, barycentrics):
    """(m, k) float64: per-triangle corner values (t, 3, k) at barycentrics (m, 3) of triangles (m,)."""
    return np.einsum("mc,mck->mk", barycentrics, corner_values[triangle])


def sample_uvs(uv_triangles, triangle, barycentrics):
    """(m, 2) float64 UV of each sample (the clamped point, on its triangle)."""
    return interpolate(np.asarray(uv_triangles, dtype=np.float64), triangle, barycentrics)


def sample_points(corner_positions, corner_normals, triangle, barycentrics):
    """(positions (m, 3), unit normals (m, 3), usable (m,) bool) of samples.

    corner_positions, corner_normals : (t, 3, 3) float64 world space, per triangle corner.
    A sample whose interpolated normal vanishes (opposite corner normals) is unusable.
    """
    positions = interpolate(corner_positions, triangle, barycentrics)
    normals = interpolate(corner_normals, triangle, barycentrics)
    length = np.linalg.norm(normals, axis=1)
    usable = np.isfinite(length) & (length > 1e-12)
    normals = np.where(usable[:, None], normals / np.where(usable, length, 1.0)[:, None], 0.0)
    return positions, normals, usable


def texel_means(tile, per_sample):
    """(c, k) float64: the weighted mean of each of the tile's texels' samples (m, k) (tile.texels order).

    A texel's samples are contiguous (sorted by texel), so one reduceat sums them in a
    fixed order: the same bits whatever the tiling.
    """
    starts = np.flatnonzero(np.r_[True, tile.sample_texel[1:] != tile.sample_texel[:-1]])
    return np.add.reduceat(per_sample * tile.weight[:, None], starts, axis=0)


def face_normals(corner_positions, triangle, shading_normals):
    """(m, 3) unit geometric normals of the samples' triangles, on the side of their shading normals (m, 3).

    corner_positions : (t, 3, 3) world space. A zero-area triangle gets its shading normal.
    """
    a, b, c = (corner_positions[triangle, i] for i in range(3))
    n = np.cross(b - a, c - a)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.maximum(length, 1e-300), shading_normals)
    return np.where(np.sum(n * shading_normals, axis=1, keepdims=True) < 0, -n, n)


def towards_centroid(corner_positions, triangle, positions, surface_normals):
    """(m, 3): from each sample towards its triangle's centroid, in the triangle's plane.

    The bake nudges a ray origin along it by up to its lift (core/bake/transfer.py), as it
    does a vertex towards its faces: a sample clamped onto an island's edge then lies inside
    its face, not on the seam with a neighbouring mesh. Inside a face it moves a lift's
    length within the face, which changes nothing the rays can see.
    """
    centroid = corner_positions[triangle].mean(axis=1)
    d = centroid - positions
    return d - np.sum(d * surface_normals, axis=1, keepdims=True) * surface_normals

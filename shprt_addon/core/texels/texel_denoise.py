"""``bake --denoise`` for texel maps: the vertex bake's neighbour filter over a map's covered texels. No bpy use.

A texel's neighbours are the covered texels of its 3 x 3 block in the map. The weights are
core/bake/denoise.py's (distance in the world against the texel's own world size h_i, normal
agreement, AO agreement within the estimated noise). h_i is the distance to its nearest
neighbour (within an island, a texel's side in the world), not the mean: a texel on the border
of a UV island packed beside another has neighbours in the map that lie far away in the world,
and a mean would count them into its size. They get no weight from the distance term, and
texels across a crease get none from the normal term. The sums run over the pairs
in a fixed order, so the maps do not depend on the tiling or the threads.
"""

import numpy as np

from ..bake.denoise import neighbour_filter

#: Offsets (row, column) of a texel's neighbours in the map: its 3 x 3 block without itself.
NEIGHBOURS = tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0))


def grid_pairs(covered_index, width, height):
    """(i, j) int64 arrays: every ordered pair of covered texels in one 3 x 3 block, sorted by i then j.

    covered_index : (c,) int, the covered texels' flat indices row * width + column, increasing.
    i, j index into covered_index (0 .. c - 1)."""
    texels = np.asarray(covered_index, dtype=np.int64)
    count = texels.shape[0]
    if count == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    rows, columns = np.divmod(texels, width)
    i_parts, j_parts = [], []
    for dr, dc in NEIGHBOURS:
        r, c = rows + dr, columns + dc
        inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        target = r[inside] * width + c[inside]
        slot = np.searchsorted(texels, target)
        slot = np.minimum(slot, count - 1)
        found = texels[slot] == target
        i_parts.append(np.flatnonzero(inside)[found])
        j_parts.append(slot[found])
    keys = np.unique(np.concatenate(i_parts) * count + np.concatenate(j_parts))
    return keys // count, keys % count


def denoise_texels(values, positions, normals, covered_index, width, height, rays):
    """(c, k) float64: the covered texels' transfer ``values`` (c, k) filtered over their 3 x 3 neighbours.

    positions, normals : (c, 3) float, each texel's mean sample position and normal (unit or not:
    normalised here; a zero normal gets no neighbour). rays : rays per sample (the noise scale)."""
    n = np.asarray(normals, dtype=np.float64)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    i, j = grid_pairs(covered_index, width, height)
    p = np.asarray(positions, dtype=np.float64)
    nearest = np.full(p.shape[0], np.inf)
    np.minimum.at(nearest, i, np.linalg.norm(p[i] - p[j], axis=1))
    return neighbour_filter(values, p, n, i, j, rays, spacing=np.where(np.isfinite(nearest), nearest, 0.0))

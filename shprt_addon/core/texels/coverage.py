"""Conservative rasterisation of a mesh's UV triangles into a W x H texel grid. No bpy use.

Texel (x, y) is the square [x, x + 1] x [y, y + 1] in pixel coordinates (u W, v H);
row y = 0 is v = 0, which is also the first row of a Blender image's pixels, so a
texel's flat index y W + x is its pixel index.

Coverage is conservative: a texel belongs to every triangle whose UV triangle
overlaps its square with positive area (the separating-axis test: the square's two
axes by the triangle's bounding box, the triangle's three edge normals by its edge
functions), so a sliver thinner than a texel still gets the texels it crosses.

Each covered texel is traced at its centre on the triangle nearest to it (distance
0 inside; ties to the lowest triangle id), with barycentrics clamped into that
triangle (the closest point of the triangle to the centre) where the centre lies
outside every triangle. Where several triangles touch a texel (it straddles an edge
or a seam), it is traced at ``samples`` points spread over the square instead, each
on its own nearest triangle, and the texel is their mean (supersampling).

Memory is bounded whatever the resolution: rows go through in tiles of about
PAIR_BUDGET candidate (texel, triangle) pairs, and each tile's triangles are
expanded in chunks of the same budget, as vertices are chunked for the trace.
"""

import math

import numpy as np

#: Texel samples per tile of rows (texels x samples), and candidate (texel, triangle) pairs
#: per chunk: a tile's arrays stay near a hundred megabytes (each candidate sample of a
#: straddling texel carries some 150 bytes of corners, barycentrics and indices).
PAIR_BUDGET = 1 << 18

#: A UV triangle with less than this area in texels squared covers nothing and is
#: skipped (and counted): its barycentrics are undefined. A 1-texel sliver at 4096^2
#: has area ~1e-3 texel^2 per texel of length, far above this.
MIN_UV_AREA = 1e-12

#: A texel centre inside two triangles by more than this fraction of a texel (measured
#: as each edge function over its edge length) counts as overlapping UVs; triangles
#: that only share an edge never are (their interiors are disjoint).
OVERLAP_MARGIN = 1e-4

#: Corner i + 1 of corner i (a fancy index is cheaper than np.roll on short axes).
_NEXT = np.array([1, 2, 0])

#: Largest supersampling count per straddling texel.
MAX_TEXEL_SAMPLES = 64


def check_resolution(width, height):
    """(width, height) as ints, or ValueError naming the limit (1 .. 65535 each)."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or int(value) != value or not 1 <= int(value) <= 65535:
            raise ValueError(f"texel map {name} must be a whole number from 1 to 65535, got {value!r}")
    return int(width), int(height)


def sample_offsets(samples):
    """(samples, 2) float64 points in the unit square: the 2D Fibonacci lattice ((i + 1/2) / K, {i / phi + 1/2}).

    One sample is the centre (1/2, 1/2); more spread evenly over the square (a
    rank-1 lattice, no random numbers, so a bake stays deterministic).
    """
    if isinstance(samples, bool) or int(samples) != samples or not 1 <= samples <= MAX_TEXEL_SAMPLES:
        raise ValueError(f"texel samples must be a whole number from 1 to {MAX_TEXEL_SAMPLES}, got {samples!r}")
    i = np.arange(int(samples), dtype=np.float64)
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    return np.column_stack([(i + 0.5) / samples, np.mod(i * golden + 0.5, 1.0)])


class UVTriangles:
    """A mesh's UV triangles in pixel coordinates, with what every tile needs precomputed.

    Attributes
    ----------
    pixels : (t, 3, 2) float64, corners in pixel units (u W, v H).
    orientation : (t,) float64, +1 or -1 (the sign of the UV area), 0 for skipped triangles.
    usable : (t,) bool, UV area above MIN_UV_AREA.
    x0, x1, y0, y1 : (t,) int64, inclusive texel bounding box, clipped to the grid.
    """

    def __init__(self, uv_triangles, width, height):
        self.width, self.height = check_resolution(width, height)
        uv = np.asarray(uv_triangles, dtype=np.float64).reshape(-1, 3, 2)
        self.pixels = uv * np.array([self.width, self.height], dtype=np.float64)
        p = self.pixels
        doubled = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                   - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
        finite = np.all(np.isfinite(p), axis=(1, 2))
        self.usable = finite & (np.abs(np.where(finite, doubled, 0.0)) > 2 * MIN_UV_AREA)
        self.orientation = np.where(self.usable, np.sign(np.where(finite, doubled, 0.0)), 0.0)
        lo = np.floor(np.where(finite[:, None], p.min(axis=1), 0.0))
        hi = np.ceil(np.where(finite[:, None], p.max(axis=1), 0.0)) - 1
        self.x0 = np.clip(lo[:, 0], 0, self.width - 1).astype(np.int64)
        self.y0 = np.clip(lo[:, 1], 0, self.height - 1).astype(np.int64)
        self.x1 = np.clip(hi[:, 0], -1, self.width - 1).astype(np.int64)
        self.y1 = np.clip(hi[:, 1], -1, self.height - 1).astype(np.int64)
        inside_grid = (hi[:, 0] >= 0) & (hi[:, 1] >= 0) & (lo[:, 0] < self.width) & (lo[:, 1] < self.height)
        self.usable &= inside_grid & (self.x1 >= self.x0) & (self.y1 >= self.y0)


def edge_functions(corners, points, orientation):
    """(n, 3) float64 signed distances (in texels) of points (n, 2) from the 3 edges of triangles (n, 3, 2).

    Positive inside: edge i runs from corner i to corner i + 1 and the sign follows the
    triangle's orientation (n,), so the value is the distance from the edge's line.
    """
    a = corners
    b = corners[:, _NEXT]
    edge = b - a                                                   # (n, 3, 2)
    rel = points[:, None, :] - a
    cross = edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]
    length = np.maximum(np.hypot(edge[..., 0], edge[..., 1]), 1e-300)
    return cross * orientation[:, None] / length


def box_touches(corners, centres, orientation):
    """(n,) bool: the unit texel square about each centre (n, 2) overlaps triangle (n, 3, 2) with positive area.

    Separating axes: the bounding box is checked by the caller; an edge separates when
    the square's farthest corner on the inner side is still outside, i.e. the centre's
    signed distance plus the square's half-extent along the edge normal is <= 0.
    """
    a = corners
    edge = corners[:, _NEXT] - a
    rel = centres[:, None, :] - a
    cross = (edge[..., 0] * rel[..., 1] - edge[..., 1] * rel[..., 0]) * orientation[:, None]
    reach = 0.5 * (np.abs(edge[..., 0]) + np.abs(edge[..., 1]))
    return np.all(cross + reach > 0, axis=1)


def barycentrics_inside(corners, points, orientation):
    """(n, 3) barycentrics of points (n, 2) in triangles (n, 3, 2), and (n,) bool: inside (edges included)."""
    ax, ay = corners[..., 0], corners[..., 1]
    ex, ey = ax[:, _NEXT] - ax, ay[:, _NEXT] - ay
    cross = ex * (points[:, 1:] - ay) - ey * (points[:, :1] - ax)
    return cross[:, _NEXT] / cross.sum(axis=1, keepdims=True), np.all(cross * orientation[:, None] >= 0, axis=1)


def closest_barycentrics(corners, points, orientation):
    """(n, 3) barycentrics of the point of each triangle (n, 3, 2) closest to points (n, 2), and (n,) distances.

    Inside (every edge function >= 0): the point itself, distance 0. Outside: the
    nearest point on the three edges (each clamped to its segment). Worked on x and
    y separately, and the edge projections only for the points outside.
    """
    ax, ay = corners[..., 0], corners[..., 1]                 # (n, 3)
    ex, ey = ax[:, _NEXT] - ax, ay[:, _NEXT] - ay
    rx, ry = points[:, :1] - ax, points[:, 1:] - ay
    # cross[i]: twice the signed area of (corner i, corner i + 1, point), the weight of corner i + 2
    cross = ex * ry - ey * rx
    inside = np.all(cross * orientation[:, None] >= 0, axis=1)
    bary = cross[:, _NEXT] / cross.sum(axis=1, keepdims=True)
    distance = np.zeros(points.shape[0])
    out = np.flatnonzero(~inside)
    if out.size:
        ex, ey, rx, ry = ex[out], ey[out], rx[out], ry[out]
        t = np.clip((rx * ex + ry * ey) / np.maximum(ex * ex + ey * ey, 1e-300), 0.0, 1.0)
        gap = np.hypot(rx - t * ex, ry - t * ey)                # (o, 3)
        nearest = np.argmin(gap, axis=1)
        rows = np.arange(out.size)
        edge_bary = np.zeros((out.size, 3))
        # The foot on edge i (corner i to i + 1): 1 - t at corner i, t at corner i + 1.
        edge_bary[rows, nearest] = 1.0 - t[rows, nearest]
        edge_bary[rows, (nearest + 1) % 3] = t[rows, nearest]
        bary[out] = edge_bary
        distance[out] = gap[rows, nearest]
    return bary, distance


class TexelTile:
    """The texel samples of one tile of rows.

    Attributes
    ----------
    rows : (y_start, y_stop).
    texels : (c,) int64, the covered texels' flat indices y W + x, ascending.
    sample_texel : (m,) int64, the flat texel index of each sample (ascending, a texel's samples together).
    sample_number : (m,) int64, the sample's number within its texel (0 .. samples - 1).
    triangle : (m,) int64, the triangle each sample is traced on.
    barycentrics : (m, 3) float64, its point on that triangle (clamped into it).
    weight : (m,) float64, 1 / the number of samples of its texel.
    overlaps : (o, 2) int64, pairs of triangles whose interiors both hold some texel centre.
    """

    def __init__(self, rows, texels, sample_texel, sample_number, triangle, barycentrics, weight, overlaps):
        self.rows, self.texels = rows, texels
        self.sample_texel, self.sample_number = sample_texel, sample_number
        self.triangle, self.barycentrics, self.weight = triangle, barycentrics, weight
        self.overlaps = overlaps


def _candidate_pairs(tris, ids, y_start, y_stop):
    """(texel x, texel y, triangle id) int64 arrays of every texel in the triangles' boxes within rows."""
    x0, x1 = tris.x0[ids], tris.x1[ids]
    y0, y1 = np.maximum(tris.y0[ids], y_start), np.minimum(tris.y1[ids], y_stop - 1)
    nx, ny = x1 - x0 + 1, np.maximum(y1 - y0 + 1, 0)
    counts = nx * ny
    owner = np.repeat(np.arange(ids.size), counts)
    local = np.arange(int(counts.sum()), dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    width = nx[owner]
    return x0[owner] + local % width, y0[owner] + local // width, ids[owner]


def _touching_pairs(tris, y_start, y_stop):
    """Every (x, y, triangle) with positive-area overlap in rows [y_start, y_stop), sorted by texel then triangle."""
    ids = np.flatnonzero(tris.usable & (tris.y0 < y_stop) & (tris.y1 >= y_start))
    if ids.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty, (empty, empty)
    rows = np.minimum(tris.y1[ids], y_stop - 1) - np.maximum(tris.y0[ids], y_start) + 1
    sizes = (tris.x1[ids] - tris.x0[ids] + 1) * rows
    parts = []
    start = 0
    # Chunks of triangles whose boxes hold about PAIR_BUDGET texels in all (at least one triangle).
    bounds = np.cumsum(sizes)
    while start < ids.size:
        stop = int(np.searchsorted(bounds, bounds[start] - sizes[start] + PAIR_BUDGET, side="right"))
        stop = max(stop, start + 1)
        x, y, t = _candidate_pairs(tris, ids[start:stop], y_start, y_stop)
        keep = box_touches(tris.pixels[t], np.column_stack([x + 0.5, y + 0.5]), tris.orientation[t])
        parts.append((x[keep], y[keep], t[keep]))
        start = stop
    x, y, t = (np.concatenate([p[i] for p in parts]) for i in range(3))
    flat = y * tris.width + x
    order = np.lexsort((t, flat))
    return flat[order], t[order], (x[order], y[order])


def _nearest_per_group(group_of_pair, distance, pair_triangle):
    """Index of the pair with the least (distance, triangle) in each group (pairs sorted by group)."""
    order = np.lexsort((pair_triangle, distance, group_of_pair))
    first = np.r_[True, group_of_pair[order][1:] != group_of_pair[order][:-1]]
    return order[first]


def default_tile_rows(width, samples):
    """Rows per tile: about PAIR_BUDGET texel samples (a straddling texel has ``samples``), at least one row."""
    return max(1, PAIR_BUDGET // (int(width) * max(1, int(samples))))


def rasterise_tiles(uv_triangles, width, height, samples=1, tile_rows=None):
    """Yield TexelTile for each tile of rows of a W x H map of UV triangles (t, 3, 2) float (u, v in [0, 1]).

    samples : points per texel that several triangles touch (sample_offsets); a texel
    that one triangle touches is traced once, at its centre (clamped into it).
    tile_rows : rows per tile (default: about PAIR_BUDGET texels).
    """
    tris = uv_triangles if isinstance(uv_triangles, UVTriangles) else UVTriangles(uv_triangles, width, height)
    offsets = sample_offsets(samples)
    rows = tile_rows or default_tile_rows(tris.width, samples)
    for y_start in range(0, tris.height, rows):
        y_stop = min(tris.height, y_start + rows)
        yield _tile(tris, offsets, y_start, y_stop)


def _tile(tris, offsets, y_start, y_stop):
    flat, tri, (x, y) = _touching_pairs(tris, y_start, y_stop)
    if flat.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return TexelTile((y_start, y_stop), empty, empty, empty, empty, np.zeros((0, 3)), np.zeros(0),
                         np.zeros((0, 2), dtype=np.int64))
    starts = np.r_[True, flat[1:] != flat[:-1]]
    group = np.cumsum(starts) - 1                              # texel number of each pair
    texels = flat[starts]
    per_texel = np.bincount(group)
    straddles = per_texel[group] > 1                           # pair belongs to a texel of several triangles
    centres = np.column_stack([x + 0.5, y + 0.5]).astype(np.float64)
    corners, orientation = tris.pixels[tri], tris.orientation[tri]
    # Overlapping UVs: a centre strictly inside two triangles.
    inside = np.all(edge_functions(corners, centres, orientation) > OVERLAP_MARGIN, axis=1)
    overlaps = _overlap_pairs(group[inside], tri[inside])
    # Single-triangle texels: one sample at the centre, clamped.
    single = ~straddles
    bary_single, _ = closest_barycentrics(corners[single], centres[single], orientation[single])
    out_texel, out_number, out_tri, out_bary = [flat[single]], [np.zeros(int(single.sum()), np.int64)], \
        [tri[single]], [bary_single]
    # Straddling texels: each of the K sample points on its nearest touching triangle.
    k = offsets.shape[0]
    pairs = np.flatnonzero(straddles)
    if pairs.size:
        rep = np.repeat(pairs, k)
        number = np.tile(np.arange(k), pairs.size)
        points = np.column_stack([x[rep], y[rep]]).astype(np.float64) + offsets[number]
        sample_group = group[rep] * k + number
        rep_corners, rep_orientation = corners[rep], orientation[rep]
        bary, inside = barycentrics_inside(rep_corners, points, rep_orientation)
        # Only samples that no touching triangle contains need the (costlier) nearest point.
        contained = np.zeros(int(sample_group.max()) + 1, dtype=bool)
        contained[sample_group[inside]] = True
        need = np.flatnonzero(~contained[sample_group])
        distance = np.where(inside, 0.0, np.inf)
        if need.size:
            bary[need], distance[need] = closest_barycentrics(rep_corners[need], points[need],
                                                              rep_orientation[need])
        chosen = _nearest_per_group(sample_group, distance, tri[rep])
        out_texel.append(flat[rep][chosen])
        out_number.append(number[chosen])
        out_tri.append(tri[rep][chosen])
        out_bary.append(bary[chosen])
    sample_texel = np.concatenate(out_texel)
    sample_number = np.concatenate(out_number)
    order = np.lexsort((sample_number, sample_texel))
    sample_texel, sample_number = sample_texel[order], sample_number[order]
    counts = np.bincount(np.searchsorted(texels, sample_texel), minlength=texels.size)
    weight = 1.0 / counts[np.searchsorted(texels, sample_texel)]
    return TexelTile((y_start, y_stop), texels, sample_texel, sample_number, np.concatenate(out_tri)[order],
                     np.concatenate(out_bary)[order], weight, overlaps)


def _overlap_pairs(group, tri):
    """(o, 2) distinct triangle pairs that share a group (texel) among the pairs given (sorted by group)."""
    if group.size < 2:
        return np.zeros((0, 2), dtype=np.int64)
    same = group[1:] == group[:-1]
    if not np.any(same):
        return np.zeros((0, 2), dtype=np.int64)
    # Pairs of neighbours in each group are enough to name the faces involved.
    pairs = np.column_stack([tri[:-1][same], tri[1:][same]])
    return np.unique(np.sort(pairs, axis=1), axis=0)


def covered_mask(tiles, width, height):
    """(height, width) bool of the covered texels of an iterable of TexelTile."""
    mask = np.zeros(width * height, dtype=bool)
    for tile in tiles:
        mask[tile.texels] = True
    return mask.reshape(height, width)


def check_uv_range(uv, tolerance=1e-6):
    """None when every UV (n, 2) lies in [0, 1] (within tolerance), else a description of the first offender.

    UDIM tiles (u beyond 1 in whole tiles) are not supported: one map holds tile 1001 only.
    """
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    if uv.size == 0:
        return None
    bad = ~np.all((uv >= -tolerance) & (uv <= 1 + tolerance), axis=1)
    if not np.any(bad):
        return None
    first = int(np.flatnonzero(bad)[0])
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    return (f"{int(bad.sum())} UV corner(s) outside [0, 1] (u {lo[0]:.3g} .. {hi[0]:.3g}, v {lo[1]:.3g} .. "
            f"{hi[1]:.3g}; corner {first})")

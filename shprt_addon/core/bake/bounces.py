"""Diffuse interreflections: RGB transfer with bounces gathered through the shadow rays. No bpy use.

Ko & Ko, "Generalize to Interreflections": "Instead of sampling visibility gather
indirect illumination ... iteratively gather using visibility PRTs". Bounce b + 1 at a
point x, per colour channel c,

    T^(b+1)_k,c(x) = integral over the rays that hit of  rho_c(h) / pi  T^b_k,c(h)  max(0, n.w) dw
                   ~ sum over hitting rays of  rho_c(h) / rays  T^b_k,c(h)

with h the first hit along w, rho its albedo, and the same cosine-weighted rays as the
shadow pass (core/bake/transfer.py; weight pi / rays each, so pi / rays * rho / pi).
T^b(h) is barycentric over the hit triangle's vertex transfers. T^0 is the shadowed
direct transfer (the same for every channel); the total is T^0 + T^1 + ... + T^N,
the transfer of irradiance arriving at x (the albedo of x itself is not in it, as in
Cycles' DIFFUSE bake without COLOR). Emission is out of scope.

What a hit reads. Every triangle of the ray scene needs vertex transfer, so the
gather works on a point set G that covers the scene: the baked objects' own sample
points first (so their direct transfer is bit-identical to the shadow bake), then
the occluders' (baked internally, never written). A ray that hits a triangle's back
sees the light that side receives (Cycles shades both sides): for every triangle
hit from behind, its corners get a back twin, the same point with the normal
reversed (global index g + its point's), whose transfer a back-face hit reads. Back twins are found by closure:
the direct pass over G records the triangles its rays hit from behind, their
corners' twins are traced, and so on until no new triangle is hit from behind.

Determinism and chunking: every per-point result is a sum over that point's own
hits in a fixed order (_GatherBaker.gather_matrix: the hits grouped per (point, triangle,
side) in ray order, then per (point, source vertex) in corner and triangle order, then
each point's pairs in source order; each group's sum depends on its own terms alone), and
the ray set is the shadow pass's (hashed per global point index), so the same seed gives
the same bits with any block size or thread count.
"""

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .blas_threads import single_threaded_blas
from .transfer import BakeCancelled, DEFAULT_RAYS_PER_BLOCK, _BlockBaker, check_points_and_normals

#: Largest number of bounces a bake takes: beyond ~8 a diffuse bounce adds far less than
#: the Monte Carlo noise (Cycles' own default is 4 diffuse bounces).
MAX_BOUNCES = 16

#: A bake with several bounces keeps each point's gather weights from the first bounce (about
#: 32 bytes per distinct (point, hit vertex) pair: ~8 kB per point at 256 rays) and applies them
#: to every later bounce instead of tracing again, while they fit in this many bytes; beyond
#: it every bounce traces again. The same bits either way.
GATHER_CACHE_BYTES = 512 * 2 ** 20

#: The direct passes keep the hits of their rays that gather light (ray, triangle, u, v, side:
#: 17 bytes each) while they fit in this many bytes, and the first bounce reads them instead
#: of tracing the same rays again (the same rays give the same hits: the same bits); beyond it
#: the first bounce traces again.
HIT_CACHE_BYTES = 512 * 2 ** 20

#: The coefficient whose energy the convergence report and --bounce-tolerance measure:
#: T_0 (the DC term) is the irradiance under a uniform white light, always >= 0.
ENERGY_COEFFICIENT = 0


@dataclass(frozen=True)
class BounceSettings:
    """How many diffuse bounces to gather and when to stop early.

    bounces : 0 (shadowed direct transfer only) .. MAX_BOUNCES.
    tolerance : stop after a bounce whose energy (ENERGY_COEFFICIENT, summed over the
        baked points and channels) is below this fraction of the total before it; 0 never stops early.
    """

    bounces: int = 0
    tolerance: float = 0.0

    def __post_init__(self):
        if isinstance(self.bounces, bool) or int(self.bounces) != self.bounces or not 0 <= self.bounces <= MAX_BOUNCES:
            raise ValueError(f"bounces must be a whole number from 0 to {MAX_BOUNCES}, got {self.bounces!r}")
        if not (math.isfinite(self.tolerance) and 0 <= self.tolerance < 1):
            raise ValueError(f"bounce tolerance must be from 0 to below 1, got {self.tolerance!r}")


class SurfaceAlbedo:
    """The diffuse albedo of every triangle of the ray scene, per channel, where a ray hits it.

    Parameters
    ----------
    corner_albedo : (t, 3, 3) float, RGB albedo at each triangle corner (a constant
        material repeats one colour; a color attribute gives each corner its own),
        interpolated barycentrically at the hit.
    texture_index : optional (t,) int, the texture in ``textures`` whose colour multiplies
        the corner albedo at the hit, -1 for none.
    corner_uvs : optional (t, 3, 2) float, each corner's UV (needed with textures).
    textures : sequence of (h, w, 3) float arrays, linear RGB, row 0 at v = 0 (Blender's
        image pixel order); sampled bilinearly with wrap-around (Blender's Repeat).
    Values are clamped to [0, 1] here; the caller warns about what it clamps.
    """

    def __init__(self, corner_albedo, texture_index=None, corner_uvs=None, textures=()):
        self.corner_albedo = np.clip(np.asarray(corner_albedo, dtype=np.float64).reshape(-1, 3, 3), 0.0, 1.0)
        count = self.corner_albedo.shape[0]
        self.texture_index = (np.full(count, -1, dtype=np.int64) if texture_index is None
                              else np.asarray(texture_index, dtype=np.int64).reshape(count))
        self.corner_uvs = None if corner_uvs is None else np.asarray(corner_uvs, dtype=np.float64).reshape(count, 3, 2)
        self.textures = [np.clip(np.asarray(t, dtype=np.float64)[..., :3], 0.0, 1.0) for t in textures]
        if np.any(self.texture_index >= 0) and self.corner_uvs is None:
            raise ValueError("textured triangles need corner UVs")
        if np.any(self.texture_index >= len(self.textures)):
            raise ValueError("texture index out of range")
        # Constant materials give each triangle one colour: then a hit needs no interpolation.
        same = np.all(self.corner_albedo == self.corner_albedo[:, :1], axis=(1, 2))
        self.triangle_albedo = self.corner_albedo[:, 0] if np.all(same) else None

    @classmethod
    def uniform(cls, triangles, rgb):
        """Every one of ``triangles`` triangles the same (3,) albedo."""
        return cls(np.broadcast_to(np.asarray(rgb, dtype=np.float64), (int(triangles), 3, 3)))

    def at(self, triangle, u, v):
        """(m, 3) float64 albedo of hits on ``triangle`` (m,) at barycentrics ``u``, ``v`` (m,)."""
        if self.triangle_albedo is not None and not self.textures:
            return self.triangle_albedo[triangle]
        w = _weights(u, v)
        albedo = (self.triangle_albedo[triangle] if self.triangle_albedo is not None
                  else np.einsum("mj,mjc->mc", w, self.corner_albedo[triangle]))
        textured = self.texture_index[triangle]
        for index in np.unique(textured[textured >= 0]):
            rows = np.flatnonzero(textured == index)
            uv = np.einsum("mj,mjc->mc", w[rows], self.corner_uvs[triangle[rows]])
            albedo[rows] *= sample_bilinear(self.textures[index], uv)
        return albedo


def sample_bilinear(image, uv):
    """(m, 3) of an (h, w, 3) image at (m, 2) UVs, bilinear, repeating (pixel centres at (i + 0.5) / w)."""
    h, w = image.shape[:2]
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64) % w, y0.astype(np.int64) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    return ((1 - fy) * ((1 - fx) * image[y0, x0] + fx * image[y0, x1])
            + fy * ((1 - fx) * image[y1, x0] + fx * image[y1, x1]))


def _weights_by_corner(u, v):
    """(3, m) float64 barycentric weights (1 - u - v, u, v), one contiguous row per corner."""
    weights = np.empty((3, np.size(u)))
    weights[1], weights[2] = u, v
    np.subtract(1.0, weights[1], out=weights[0])
    weights[0] -= weights[2]
    return weights


def _weights(u, v):
    """(m, 3) float64 barycentric weights (1 - u - v, u, v) of the hit triangle's corners."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    return np.stack([1.0 - u - v, u, v], axis=1)


class _RecordingTracer:
    """An occluder for _BlockBaker that asks an intersector and keeps this thread's last hits.

    The shadow pass's tracing code (the lift, the ray set, the rays below a point's own
    faces) stays the one in core/bake/transfer.py; only the query becomes an intersect.
    """

    def __init__(self, intersector):
        self.intersector = intersector
        self.name, self.centre = intersector.name, intersector.centre
        self.diagonal, self.to_unit = intersector.diagonal, intersector.to_unit
        self.local = threading.local()

    def occluded(self, origins, directions):
        hits = self.intersector.intersect(origins, directions)
        self.local.hits, self.local.directions = hits, directions
        return hits.triangle >= 0


class _GatherBaker(_BlockBaker):
    """The shadow pass's block baker, with the intersect query and the gather.

    Its ``indices`` (n,) int64 (optional, _BlockBaker's) are the points' global indices where
    they are not first_index, first_index + 1, ... (the back twins')."""

    def hits(self, start, stop):
        """Trace points [start, stop): (RayHits, (n*rays,) bool contributing)."""
        self.trace(start, stop)
        return self._recorded_hits(start, stop)

    def _recorded_hits(self, start, stop):
        """(RayHits, contributing) of the rays this thread traced last, for points [start, stop)."""
        count, rays = stop - start, self.settings.rays
        local = self.occluder.local
        hits = local.hits
        contributing = hits.triangle >= 0
        if getattr(self, "face_normals", None) is not None:
            # Rays below the point's own faces are blocked in the shadow pass; they gather nothing.
            below = self.below_own_faces(np.asarray(local.directions).reshape(count, rays, 3), start, stop)
            contributing &= ~below.ravel()
        return hits, contributing

    def direct(self, start, stop, keep_hits=None):
        """((n, k) direct transfer, sorted triangle ids hit from behind) of points [start, stop).

        keep_hits : optional _HitStore; the block's contributing hits go into it (keyed by start).
        """
        transfer = self.bake(start, stop)
        hits = self.occluder.local.hits
        if keep_hits is not None and keep_hits.open:
            keep_hits.keep(start, _HitRecord(stop - start, *self._recorded_hits(start, stop)))
        return transfer, np.unique(hits.triangle[hits.back])

    def direct_and_matrix(self, start, stop, size, front, back, albedo):
        """((n, k) direct transfer, _GatherMatrix) of points [start, stop) from one trace: the shadow
        pass's rays (bake's, so the direct part is bake_transfer's bit for bit) are the gather's."""
        transfer = self.bake(start, stop)
        recorded = _HitRecord(stop - start, *self._recorded_hits(start, stop))
        return transfer, self.gather_matrix(start, stop, size, front, back, albedo, recorded)

    def gather(self, start, stop, source, front, back, albedo):
        """(n, k, 3) float64: one bounce at points [start, stop) from ``source`` (g + 1, k, 3).

        front, back : (t, 3) int64 rows of ``source`` a hit on a triangle's front or back
        reads at each corner (the last row of ``source`` is zero: corners with no point).
        """
        if not isinstance(source, _SourceColumns):
            source = _SourceColumns(source)
        return self.gather_matrix(start, stop, source.shape[0], front, back, albedo).apply(source)

    def gather_matrix(self, start, stop, size, front, back, albedo, recorded=None):
        """The _GatherMatrix of points [start, stop) over a source of ``size`` rows (see gather).

        recorded : optional _HitRecord of a block starting at ``start`` with at least these points
        (the direct pass's): its hits are read instead of tracing the same rays again.
        """
        count, rays = stop - start, self.settings.rays
        if recorded is None:
            hits, contributing = self.hits(start, stop)
            rows = np.flatnonzero(contributing)
            triangle, u, v, back_hit = hits.triangle[rows], hits.u[rows], hits.v[rows], hits.back[rows]
        else:
            rows, triangle, u, v, back_hit = recorded.first_points(count)
        if rows.size == 0:
            return _GatherMatrix(count, rays, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)))
        triangle = triangle.astype(np.int64)
        # Two groupings, each one sort of packed keys (_groups), both point-major, so every sum
        # below runs over one point's own hits in a fixed order: per point the same bits in any
        # block. First the hits per (point, triangle, side): a point's rays often hit the same
        # triangle (a large face, a coarse mesh), and one sort of h keys is cheaper than of 3h.
        # Keys are bit fields (point above triangle and side, point above source row): no divisions.
        side_bits = (2 * front.shape[0]).bit_length()
        order, starts, hit_keys = _groups(((rows // rays) << side_bits) | (triangle << 1) | back_hit)
        hit_point = hit_keys >> side_bits                                                    # (q,)
        hit_triangle = (hit_keys & ((1 << side_bits) - 1)) >> 1                              # (q,)
        barycentric = _weights_by_corner(u[order], v[order])                                 # (3, h)
        if albedo.triangle_albedo is not None and not albedo.textures:
            # A constant colour per triangle: sum the barycentrics first, then one product per group.
            summed = np.stack([np.add.reduceat(b, starts) for b in barycentric])             # (3, q)
            colour = np.take(albedo.triangle_albedo, hit_triangle, axis=0)                   # (q, 3)
            weight = [(summed * colour[:, c]).ravel() for c in range(3)]                     # 3 x (3q,)
        else:
            hit_albedo = albedo.at(triangle[order], u[order], v[order])                      # (h, 3)
            weight = [np.stack([np.add.reduceat(b * hit_albedo[:, c], starts) for b in barycentric]).ravel()
                      for c in range(3)]
        # Then per (point, source row): the vertex each corner reads (front, or its back twin),
        # entries corner-major (corner j of every group, then j + 1), as ``weight`` lays them out.
        corners = np.stack([np.take(front[:, j], hit_triangle) for j in range(3)])         # (3, q)
        behind = np.flatnonzero(hit_keys & 1)
        if behind.size:
            corners[:, behind] = back[hit_triangle[behind]].T
        row_bits = int(size).bit_length()
        order, starts, pairs = _groups(((hit_point << row_bits)[None, :] | corners).ravel())
        summed = np.stack([np.add.reduceat(np.take(w, order), starts) for w in weight])      # (3, u)
        return _GatherMatrix(count, rays, pairs >> row_bits, pairs & ((1 << row_bits) - 1), summed.T)


class _HitRecord:
    """The contributing hits of one block of points, as the gather reads them.

    rows (h,) int32: the ray (point * rays + ray) in the block; triangle (h,) int32; u, v (h,)
    float32; back (h,) bool. count: the block's points.
    """

    def __init__(self, count, hits, contributing):
        self.count = count
        rows = np.flatnonzero(contributing)
        self.rows = rows.astype(np.int32 if contributing.size < 2 ** 31 else np.int64)
        self.triangle, self.u, self.v = hits.triangle[rows], hits.u[rows], hits.v[rows]
        self.back = hits.back[rows]
        self.rays_per_point = contributing.size // max(count, 1)

    @property
    def nbytes(self):
        return self.rows.nbytes + self.triangle.nbytes + self.u.nbytes + self.v.nbytes + self.back.nbytes

    def first_points(self, count):
        """(rows int64, triangle, u, v, back) of the hits of the block's first ``count`` points."""
        end = self.rows.size if count >= self.count else int(np.searchsorted(self.rows, count * self.rays_per_point))
        return (self.rows[:end].astype(np.int64), self.triangle[:end], self.u[:end], self.v[:end],
                self.back[:end])


class _HitStore:
    """Every block's _HitRecord of one direct pass, while they fit ``budget`` bytes in all (shared
    by the passes of one bake); once over, it drops them all and keeps nothing more."""

    def __init__(self, budget, shared=None):
        self.records = {}
        self.shared = shared if shared is not None else {"bytes": 0, "open": budget > 0, "stores": [],
                                                         "lock": threading.Lock()}
        self.budget = budget
        self.shared["stores"].append(self)

    @property
    def open(self):
        return self.shared["open"]

    def sibling(self):
        """A store for another pass of the same bake, sharing the budget."""
        return _HitStore(self.budget, self.shared)

    def keep(self, start, record):
        with self.shared["lock"]:
            if not self.shared["open"]:
                return
            self.shared["bytes"] += record.nbytes
            if self.shared["bytes"] > self.budget:
                self.shared["open"] = False
                for store in self.shared["stores"]:
                    store.records.clear()
                return
            self.records[start] = record

    def get(self, start):
        """The record of the block starting at ``start``, or None (not kept)."""
        return self.records.get(start) if self.shared["open"] else None

    def points_to_trace(self, count, rays, rays_per_block):
        """How many of points [0, count) lie in blocks (as _run_blocks cuts them) with no record."""
        per_block = max(1, rays_per_block // rays)
        return sum(min(count, a + per_block) - a for a in range(0, count, per_block) if self.get(a) is None)

    def release(self):
        """Drop every pass's records (the first bounce has read them)."""
        for store in self.shared["stores"]:
            store.records.clear()


def _groups(keys):
    """(order (n,), starts (u,), distinct keys (u,)) of (n,) int64 keys >= 0 (n >= 1), by one sort.

    keys[order] is sorted with equal keys in input order; their runs begin at ``starts``. The
    position of each key is packed below it so that one np.sort (no argsort) orders both.
    """
    n = keys.size
    bits = max(1, int(n - 1).bit_length())
    if int(keys.max()) >= 2 ** (63 - bits):
        order = np.argsort(keys, kind="stable")
        ordered = keys[order]
    else:
        packed = np.sort((keys << bits) | np.arange(n, dtype=np.int64))
        order = packed & ((1 << bits) - 1)
        ordered = packed >> bits
    first = np.empty(n, dtype=bool)
    first[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    return order, starts, ordered[starts]


class _SourceColumns:
    """A bounce's source transfer (rows, k, 3) laid out as (k, 3, rows): each coefficient and
    channel one contiguous row, read once per bounce and by every block's _GatherMatrix."""

    def __init__(self, source):
        source = np.asarray(source, dtype=np.float64)
        self.shape = source.shape
        self.columns = np.ascontiguousarray(source.transpose(1, 2, 0))


class _GatherMatrix:
    """One block's bounce as weights: point (u,) and source row (u,) int64 of each distinct pair,
    their summed albedo-times-barycentric weights (u, 3); the same for every bounce, so a bake
    with several bounces traces once and applies it to each bounce's transfer."""

    def __init__(self, count, rays, points, sources, summed):
        self.count, self.rays = count, rays
        self.sources = sources.astype(np.int32 if sources.max(initial=0) < 2 ** 31 else np.int64)
        self.weights = np.ascontiguousarray(np.asarray(summed, dtype=np.float64).T)      # (3, u)
        self.first = np.searchsorted(points, np.arange(count))
        self.has_hits = np.diff(np.r_[self.first, points.size]) > 0

    @property
    def nbytes(self):
        return self.sources.nbytes + self.weights.nbytes + self.first.nbytes + self.has_hits.nbytes

    def apply(self, source):
        """(count, k, 3) float64 gathered from ``source``: a _SourceColumns (or a (rows, k, 3) array)."""
        if not isinstance(source, _SourceColumns):
            source = _SourceColumns(source)
        k = source.shape[1]
        out = np.zeros((self.count, k, 3), dtype=np.float64)
        if self.sources.size:
            # One coefficient and channel at a time, each a contiguous row: read the pairs' source
            # values, weight them, and sum each point's pairs in pair order (reduceat over one
            # point's run), then the weight pi / rays of a cosine-weighted ray times rho / pi: rho / rays.
            starts = self.first[self.has_hits]
            sources = self.sources.astype(np.intp)        # np.take would convert int32 once per row
            gathered = np.empty((k, 3, starts.size))
            value = np.empty(self.sources.size)
            for j in range(k):
                for c in range(3):
                    np.take(source.columns[j, c], sources, out=value)
                    value *= self.weights[c]
                    gathered[j, c] = np.add.reduceat(value, starts)
            out[self.has_hits] = gathered.transpose(2, 0, 1)
        return out / self.rays


def _run_blocks(count, rays, rays_per_block, workers, work, should_cancel, on_block=None):
    """[work(start, stop) for each block of points [0, count)], in threads, in block order.

    on_block : optional callable(points done so far), called in the calling thread as each
    block's result arrives (in block order), so a progress display moves within a pass.
    """
    per_block = max(1, rays_per_block // rays)
    blocks = [(a, min(count, a + per_block)) for a in range(0, count, per_block)]
    workers = max(1, min(workers or os.cpu_count() or 1, len(blocks)))
    stopped = threading.Event()

    def run(block):
        if stopped.is_set():
            return None
        if should_cancel is not None and should_cancel():
            stopped.set()
            return None
        try:
            return work(*block)
        except BaseException:
            stopped.set()
            raise

    results = []

    def collect(result, block):
        results.append(result)
        if on_block is not None and result is not None:
            on_block(block[1])

    if workers == 1:
        for block in blocks:
            collect(run(block), block)
    else:
        with single_threaded_blas(), ThreadPoolExecutor(max_workers=workers) as pool:
            for result, block in zip(pool.map(run, blocks), blocks):
                collect(result, block)
    if stopped.is_set() and any(r is None for r in results):
        raise BakeCancelled("bake cancelled")
    return results


class GatherPoints:
    """The point set G of the whole ray scene and how its triangles' corners map onto it.

    Parameters
    ----------
    positions, normals : (g, 3) float64, every point of the scene (the baked objects'
        sample points first).
    corner_points : (t, 3) int64, the point of each corner of each ray-scene triangle
        (the traced triangles, in the back end's order), -1 for a corner with no point.
    geometry : optional dict of per-point arrays bake_transfer takes besides points and
        normals (spacing (g,), inward (g, 3), face_normals (g, 3)), passed through.
    """

    def __init__(self, positions, normals, corner_points, geometry=None):
        self.positions, self.normals = check_points_and_normals(positions, normals)
        self.corner_points = np.asarray(corner_points, dtype=np.int64).reshape(-1, 3)
        if self.corner_points.size and self.corner_points.max() >= self.positions.shape[0]:
            raise ValueError("corner points out of range")
        self.geometry = {k: v for k, v in (geometry or {}).items() if v is not None}

    def subset(self, rows, back=False):
        """(positions, normals, geometry) of ``rows``; ``back`` reverses the sides."""
        geometry = {k: np.asarray(v)[rows] for k, v in self.geometry.items()}
        normals = self.normals[rows]
        if back:
            normals = -normals
            if "face_normals" in geometry:
                geometry["face_normals"] = -geometry["face_normals"]
        return self.positions[rows], normals, geometry


class BounceResult:
    """What a bake with bounces gives for the baked points (the first ``targets`` points of G).

    direct : (p, k) float64, the shadowed direct transfer (bit-identical to bake_transfer's).
    total : (p, k, 3) float64, direct + every bounce done, per channel.
    bounce_energy : (bounces_done + 1, p, 3) float64, T_ENERGY_COEFFICIENT of the direct
        transfer (index 0) and of each bounce, per point and channel.
    bounces_done : int; stopped_early : bool (the tolerance ended it before ``bounces``).
    rays : int, rays traced in all (direct passes of G and its back twins, and the gathers).
    back_points : int, back twins traced.
    sources : with ``all_rows``, the GatherSources of every point of G and its back twins (what a
        further gather at other points reads, core/bake/bounce_at_points.py); else None.
    """

    def __init__(self, direct, total, bounce_energy, bounces_done, stopped_early, rays, back_points, sources=None):
        self.direct, self.total, self.bounce_energy = direct, total, bounce_energy
        self.bounces_done, self.stopped_early = bounces_done, stopped_early
        self.rays, self.back_points = rays, back_points
        self.sources = sources


class GatherSources:
    """What a hit on a ray-scene triangle reads, for a gather at points outside G.

    total : (g + twins + 1, k, 3) float64, the total transfer (direct + every bounce done) of
        every point of G, then of every back twin, then a zero row (corners with no point).
    energy : (bounces_done + 1, g + twins + 1, 3) float64, T_ENERGY_COEFFICIENT of the direct
        transfer and of each bounce, per row (the zero row last).
    front, back : (t, 3) int64 rows of ``total`` a hit on a triangle's front or back reads at each corner.
    """

    def __init__(self, total, energy, front, back):
        self.total, self.energy, self.front, self.back = total, energy, front, back


#: How far from unit length the gather's normals may be when trace_gather_direct is given them: a few
#: float64 ulps, what normalising a unit vector again can move it by.
UNIT_NORMAL_TOLERANCE = 1e-12


def trace_gather_direct(positions, normals, intersector, settings, first_index=0, geometry=None,
                        rays_per_block=DEFAULT_RAYS_PER_BLOCK, workers=None, should_cancel=None):
    """The gather's first pass over points of G: their direct transfer and the triangles their rays hit from behind.

    positions, normals : (n, 3) float64, G's points [first_index, first_index + n) (a range of them:
        a job's worker traces one range, core/job and farm/trace_range.py).
    geometry : optional dict of their per-point arrays (GatherPoints.geometry's rows).
    Returns ((n, bands**2) float64 direct transfer, sorted unique int64 ids of the triangles hit
    from behind). The rows are bake_with_bounces' own for these points, bit for bit (the rays
    hash the global index), so ranges traced anywhere merge into its ``front_direct``.
    """
    # G's normals are unit already (GatherPoints made them so); normalising them again moves an ulp
    # here and there, and the rows would not be bake_with_bounces' bit for bit: checked, used as given.
    positions, unit = check_points_and_normals(positions, normals)
    normals = np.asarray(normals, dtype=np.float64)
    if not np.allclose(unit, normals, rtol=0, atol=UNIT_NORMAL_TOLERANCE):
        raise ValueError("the gather's normals must be unit length (GatherPoints' normals)")
    tracer = _RecordingTracer(intersector)
    side = _GatherBaker(positions, normals, tracer, settings, first_index,
                        **{k: v for k, v in (geometry or {}).items() if v is not None})
    blocks = _run_blocks(positions.shape[0], settings.rays, rays_per_block, workers, side.direct, should_cancel)
    rows = np.concatenate([b[0] for b in blocks]) if blocks else np.zeros((0, settings.bands ** 2))
    back_hit = np.unique(np.concatenate([b[1] for b in blocks] + [np.zeros(0, np.int64)])).astype(np.int64)
    return rows, back_hit


def bake_with_bounces(gather_points, targets, intersector, settings, bounce_settings, albedo,
                      rays_per_block=DEFAULT_RAYS_PER_BLOCK, workers=None, should_cancel=None, progress=None,
                      front_direct=None, all_rows=False):
    """Direct transfer and diffuse bounces of the first ``targets`` points of ``gather_points``.

    Parameters
    ----------
    gather_points : GatherPoints of the whole ray scene.
    targets : int, how many of its first points are baked (the rest only feed the gather).
    intersector : a back end with ``intersect`` (raytrace/occluder.py Intersector) over the
        triangles ``gather_points.corner_points`` describes.
    settings : core.bake.transfer.TransferSettings; bounce_settings : BounceSettings.
    albedo : SurfaceAlbedo of the same triangles.
    progress : optional callable(stage str, done int, total int): the points of the pass
        ``stage`` done of its total ('direct', 'back faces', then 'bounce 1', 'bounce 2', ...),
        called as each block of a pass finishes (in the calling thread) and once at its end
        with done == total. A cancel or an error stops the calls.
    front_direct : optional (rows (g, bands**2), back-hit triangle ids): the first pass over G
        traced elsewhere (trace_gather_direct over ranges of G, merged); it is not traced again.
    all_rows : every point of G and every back twin gathers every bounce (the last too), and
        the result's ``sources`` keep their totals: the source of one more bounce gathered at
        other points (texel samples, core/bake/bounce_at_points.py).
    Returns
    -------
    BounceResult.
    """
    g = gather_points.positions.shape[0]
    if not 0 <= targets <= g:
        raise ValueError("targets must be within the gather points")
    rays = settings.rays
    tracer = _RecordingTracer(intersector)

    def baker(positions, normals, geometry, indices):
        return _GatherBaker(positions, normals, tracer, settings, 0, indices=indices, **geometry)

    def report(stage, done, total):
        if progress is not None:
            progress(stage, done, total)

    def meter(stage, total, before=0):
        """on_block for _run_blocks: the pass ``stage``'s points done (``before`` from its earlier sides)."""
        return None if progress is None else (lambda done: progress(stage, before + done, total))

    # Direct passes: G's front points, then back twins until no new triangle is hit from behind.
    traced = 0
    sides = [(baker(gather_points.positions, gather_points.normals, gather_points.geometry, None),
              np.arange(g))]
    # The direct passes keep their hits for the first bounce (HIT_CACHE_BYTES): its rays are theirs.
    # A first pass traced elsewhere (front_direct) leaves no hits here: the first bounce traces G.
    stores = [_HitStore(HIT_CACHE_BYTES)]
    if front_direct is None:
        direct_blocks = _run_blocks(g, rays, rays_per_block, workers,
                                    lambda a, b: sides[0][0].direct(a, b, stores[0]), should_cancel,
                                    meter("direct", g))
        direct = [np.concatenate([b[0] for b in direct_blocks])] if g else [np.zeros((0, settings.bands ** 2))]
        back_hit = np.unique(np.concatenate([b[1] for b in direct_blocks] + [np.zeros(0, np.int64)]))
    else:
        rows, back_hit = front_direct
        rows = np.asarray(rows, dtype=np.float64)
        if rows.shape != (g, settings.bands ** 2):
            raise ValueError(f"front_direct rows of shape {rows.shape} for {g} gather points")
        direct = [rows]
        back_hit = np.unique(np.asarray(back_hit, dtype=np.int64))
        if back_hit.size and not 0 <= back_hit[0] <= back_hit[-1] < gather_points.corner_points.shape[0]:
            raise ValueError("front_direct names triangles outside the ray scene")
    traced += g * rays
    twin_of = np.full(g, -1, dtype=np.int64)           # row in the stacked source of each point's back twin
    twins = 0
    report("direct", g, g)
    while back_hit.size:
        needed = np.unique(gather_points.corner_points[back_hit].ravel())
        needed = needed[(needed >= 0)]
        new = needed[twin_of[needed] < 0]
        if new.size == 0:
            break
        twin_of[new] = g + twins + np.arange(new.size)
        positions, normals, geometry = gather_points.subset(new, back=True)
        # A twin's random numbers hash g + its point's index: independent of the order
        # in which twins are found, so a slow reference can bake every twin and match.
        side = baker(positions, normals, geometry, g + new)
        store = stores[0].sibling()
        stores.append(store)
        blocks = _run_blocks(new.size, rays, rays_per_block, workers,
                             lambda a, b, s=side, kept=store: s.direct(a, b, kept), should_cancel,
                             meter("back faces", twins + new.size, twins))
        direct.append(np.concatenate([b[0] for b in blocks]))
        sides.append((side, new))
        traced += new.size * rays
        twins += new.size
        back_hit = np.unique(np.concatenate([b[1] for b in blocks]))
        report("back faces", twins, twins)
    stacked_direct = np.concatenate(direct)                                # (g + twins, k)

    corner = gather_points.corner_points
    zero_row = g + twins
    front = np.where(corner >= 0, corner, zero_row)
    back = np.where(corner >= 0, twin_of[np.where(corner >= 0, corner, 0)], zero_row)
    back = np.where(back >= 0, back, zero_row)

    k = settings.bands ** 2
    previous = np.repeat(stacked_direct[:, :, None], 3, axis=2)
    total = previous[:targets].copy()
    energy = [previous[:targets, ENERGY_COEFFICIENT, :].copy()]
    done, stopped_early = 0, False
    size = g + twins + 1
    running = previous.copy() if all_rows else None          # (g + twins, k, 3): every row's total
    all_energy = [previous[:, ENERGY_COEFFICIENT, :].copy()] if all_rows else None
    cached = None            # per side, its blocks' _GatherMatrix, kept from bounce 1 within the budget
    for bounce in range(1, bounce_settings.bounces + 1):
        source = _SourceColumns(np.concatenate([previous, np.zeros((1, k, 3))]))
        # At the last bounce only the baked points gather, unless every row's total is kept.
        last = bounce == bounce_settings.bounces and not all_rows
        stage = f"bounce {bounce}"
        current = []
        if cached is None and not last:
            matrices, gathered, pass_total = [], 0, g + twins
            for (side, rows), store in zip(sides, stores):
                matrices.append(_run_blocks(rows.size, rays, rays_per_block, workers,
                                            lambda a, b, s=side, kept=store: s.gather_matrix(
                                                a, b, size, front, back, albedo, kept.get(a) if bounce == 1 else None),
                                            should_cancel, meter(stage, pass_total, gathered)))
                gathered += rows.size
                traced += (store.points_to_trace(rows.size, rays, rays_per_block) if bounce == 1
                           else rows.size) * rays
            current = [np.concatenate([m.apply(source) for m in blocks] or [np.zeros((0, k, 3))])
                       for blocks in matrices]
            if sum(m.nbytes for blocks in matrices for m in blocks) <= GATHER_CACHE_BYTES:
                cached = matrices
        elif cached is not None:
            for blocks, (side, rows) in zip(cached, sides):
                if last and rows is not sides[0][1]:
                    current.append(np.zeros((0, k, 3)))
                    continue
                current.append(np.concatenate([m.apply(source) for m in blocks] or [np.zeros((0, k, 3))]))
            if last:
                current[0] = current[0][:targets]
        else:
            counts = [targets if last and rows is sides[0][1] else (0 if last else rows.size) for _, rows in sides]
            gathered, pass_total = 0, sum(counts)
            for ((side, rows), store), count in zip(zip(sides, stores), counts):
                # At the last bounce only the baked points (the first rows of the front side) gather.
                if count == 0:
                    current.append(np.zeros((0 if last else rows.size, k, 3)))
                    continue
                store = store if bounce == 1 else None
                blocks = _run_blocks(count, rays, rays_per_block, workers,
                                     lambda a, b, s=side, kept=store: s.gather_matrix(
                                         a, b, size, front, back, albedo, kept.get(a) if kept is not None else None
                                     ).apply(source), should_cancel, meter(stage, pass_total, gathered))
                gathered += count
                current.append(np.concatenate(blocks))
                traced += (store.points_to_trace(count, rays, rays_per_block) if store is not None else count) * rays
        if bounce == 1:
            stores[0].release()              # read by the first bounce: no later bounce needs them
        current = np.concatenate(current)
        total += current[:targets]
        energy.append(current[:targets, ENERGY_COEFFICIENT, :].copy())
        if all_rows:
            running += current
            all_energy.append(current[:, ENERGY_COEFFICIENT, :].copy())
        done = bounce
        gathered_rows = current.shape[0]
        report(stage, gathered_rows, gathered_rows)
        if last or bounce == bounce_settings.bounces:
            break
        added = float(energy[-1].sum())
        before = float(sum(e.sum() for e in energy[:-1]))
        if bounce_settings.tolerance > 0 and added < bounce_settings.tolerance * before:
            stopped_early = True
            break
        if should_cancel is not None and should_cancel():
            raise BakeCancelled("bake cancelled")
        previous = current
    if not np.all(np.isfinite(total)):
        raise FloatingPointError("the bounce gather produced NaN or Inf transfer values")
    sources = None
    if all_rows:
        if not np.all(np.isfinite(running)):
            raise FloatingPointError("the bounce gather produced NaN or Inf transfer values")
        sources = GatherSources(np.concatenate([running, np.zeros((1, k, 3))]),
                                np.concatenate([np.stack(all_energy), np.zeros((done + 1, 1, 3))], axis=1),
                                front, back)
    return BounceResult(stacked_direct[:targets], total, np.stack(energy), done, stopped_early, traced, twins,
                        sources)


def gather_once(gather_points, intersector, settings, albedo, source, rays_per_block=DEFAULT_RAYS_PER_BLOCK,
                workers=None, first_index=0, rows=None):
    """(n, k, 3) one bounce at ``gather_points`` (or its ``rows``) from a given ``source`` (g, k, 3).

    Front and back hits both read ``source`` at the triangle's corners (no back twins):
    for tests and known answers (a constant source inside a closed sphere gives rho * source).
    """
    tracer = _RecordingTracer(intersector)
    rows = np.arange(gather_points.positions.shape[0]) if rows is None else np.asarray(rows)
    positions, normals, geometry = gather_points.subset(rows)
    side = _GatherBaker(positions, normals, tracer, settings, first_index, **geometry)
    source = _SourceColumns(np.concatenate([np.asarray(source, dtype=np.float64),
                                            np.zeros((1,) + np.shape(source)[1:])]))
    zero_row = source.shape[0] - 1
    table = np.where(gather_points.corner_points >= 0, gather_points.corner_points, zero_row)
    blocks = _run_blocks(rows.size, settings.rays, rays_per_block, workers,
                         lambda a, b: side.gather(a, b, source, table, table, albedo), None)
    return np.concatenate(blocks) if blocks else np.zeros((0,) + source.shape[1:])

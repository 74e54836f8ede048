"""Transfer vectors by shadow rays: T_k = integral of V(w) max(0, n.w) Y_k(w) dw. No bpy use.

Ko & Ko's "Projecting Visibility Function" loop (Ko and Ko 2008), reorganised so
that the per-ray work in Python is small (the paper: "Visibility is the key
bottleneck"; the per-ray overhead is where a Python baker loses):

- Rays are cosine-distributed (hemisphere_sampling.py), so each has weight pi/rays.
- With the default 'fibonacci' sampler every vertex traces one fixed set of local
  directions, turned by a random azimuth about its normal. Their SH values are a
  fixed (rays, bands**2) table, so the local transfer of a block of vertices is one
  matrix product of the visibility mask with it; the bands**2 local coefficients
  are then rotated into world space per vertex (rotate_local_to_world), which
  costs a few hundred flops per vertex instead of bands**2 flops per ray.
- The other samplers draw per-vertex directions and evaluate the basis per ray.

Unoccluded-exact estimator: the visible rays' sum is corrected by the visible
fraction times (exact unoccluded transfer - the point set's unoccluded sum). A
vertex that sees the whole hemisphere gets exactly A_l Y_lm(n) and a vertex that
sees nothing gets exactly 0, whatever the ray count; in between the correction is
the point set's own quadrature error, which is small (O(1/rays) for Fibonacci).

Determinism and chunking: every random number hashes (seed, global point index);
sums over rays are exact (the SH values are rounded to a fixed-point grid fine
enough to lose nothing that matters, 2^-31 at 2^20 rays, yet coarse enough that a
sum of up to 2^20 of them is exact in float64's 53 bits, so no order of summation
can change a bit), and everything else is elementwise per point.
So baking points [a, b) with ``first_index=a`` gives bit-identical rows to a bake
of all points at once, in any number of blocks or threads.
"""

import collections
import itertools
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..bands import check_bands
from .blas_threads import single_threaded_blas
from ..sampling.hemisphere import (check_sampler, fibonacci_hemisphere, sobol_owen_hemisphere,
                                  stratified_hemisphere)
from ..sampling.space_filling import hilbert_order
from ..sh.basis import sh_basis
from ..sh.convolution import clamped_cosine_factors
from ..sh.quadrature import fibonacci_sphere
from ..sampling.frames import random_azimuth_frames
from ..vector_rows import row_max, row_norms

#: Ray origins are lifted off the surface along the normal by this fraction of the
#: point's spacing (the mean edge length of its vertex's one-ring,
#: core/bake/geometry.py: vertex_spacing), so the lift follows the local scale: a
#: small object is lifted the same whether it is baked alone or beside a 10 km
#: terrain, and scaling a scene by a power of two scales every lift exactly.
#: 1e-4 of an edge is far below any modelled gap (an edge is the finest feature a
#: mesh can model) and, on its own, about what the old rule (1e-5 of the bake's
#: diagonal) gave a mesh of 100 edges across.
RAY_OFFSET_FRACTION = 1e-4

#: The lift is never less than this many float32 ulps of the point's largest
#: coordinate in the occluder's frame. Embree intersects in float32, in a frame
#: centred on the scene and scaled to a unit diagonal (raytrace/triangle_scene.py),
#: so a point's position there is only known to half an ulp of its coordinates, and
#: so are the triangles around it; a vertex far from the centre with a fine one-ring
#: would otherwise start its rays inside its own surface (self-shadow acne). Measured:
#: a flat tilted plane is clean from one ulp (0.5 % of points darkened at half an
#: ulp, tests/core/test_extremes.py), and Suzanne 5 km from the centre of a bake
#: (a 1 cm cube 10 km away) matches its bake alone best at 1-2 ulps (0.2 % of its
#: vertices off by more than 0.05 in AO at 0 ulps, 0.0 % at 1 and 2, 0.3 % at 8:
#: a larger floor lifts a far object measurably, since one ulp there is 0.5 mm).
#: Cycles' old ray_offset moved each world coordinate by 32 ulps, but its geometry
#: was not re-centred on a scene 10 km wide.
FLOAT32_OFFSET_ULPS = 2

#: Largest ray count per vertex: fixed-point sums of 2^20 rays stay exact in float64.
MAX_RAYS = 1 << 20

#: pi * Y00 = sqrt(pi) / 2: ambient occlusion AO = T_0 / (pi Y00), so that an open
#: point has AO 1 (T_0 of an unoccluded hemisphere is pi Y00).
AO_NORMALISER = math.sqrt(math.pi) / 2.0

#: Rays per block: large enough that Embree and numpy calls amortise their
#: overhead, small enough that a block's arrays stay a few megabytes.
DEFAULT_RAYS_PER_BLOCK = 1 << 17

#: A threaded bake keeps this many blocks per worker submitted ahead: enough that no
#: worker waits for the main thread, few enough that a failure wastes little.
QUEUED_BLOCKS_PER_WORKER = 2

#: The fixed sampler's local directions and the vertex frames are rounded to
#: multiples of 2^-DIRECTION_GRID_BITS. Then every product of a frame entry and a
#: direction component is a multiple of 2^-22 below 1, and a sum of three is below
#: 2^24 units: exact in float32. So the world directions can come from one BLAS
#: product, in any order, blocked any way, and still be bit-identical. The
#: rounding turns a ray by at most ~0.05 degrees, far below the spacing of even
#: 4096 rays (about 2 degrees).
DIRECTION_GRID_BITS = 11


class BakeCancelled(Exception):
    """The bake was cancelled between blocks; nothing was returned or written."""


@dataclass(frozen=True)
class TransferSettings:
    """What a transfer bake computes. Frozen: it crosses the Blender/core line as is."""

    bands: int = 3
    rays: int = 256
    sampler: str = "fibonacci"
    seed: int = 0
    offset_fraction: float = RAY_OFFSET_FRACTION
    offset_ulps: float = FLOAT32_OFFSET_ULPS

    def __post_init__(self):
        check_bands(self.bands)
        check_sampler(self.sampler)
        if isinstance(self.rays, bool) or int(self.rays) != self.rays or not 1 <= self.rays <= MAX_RAYS:
            raise ValueError(f"rays per vertex must be a whole number from 1 to {MAX_RAYS}, got {self.rays!r}")
        if not 0 <= int(self.seed) < 2 ** 63:
            raise ValueError(f"seed must be from 0 to 2^63 - 1, got {self.seed!r}")
        if not (math.isfinite(self.offset_fraction) and self.offset_fraction >= 0):
            raise ValueError(f"ray offset fraction must be finite and >= 0, got {self.offset_fraction!r}")
        if not (math.isfinite(self.offset_ulps) and self.offset_ulps >= 0):
            raise ValueError(f"ray offset ulps must be finite and >= 0, got {self.offset_ulps!r}")


def round_to_direction_grid(values):
    """Values rounded to multiples of 2^-DIRECTION_GRID_BITS (see there)."""
    scale = 2.0 ** DIRECTION_GRID_BITS
    return np.round(np.asarray(values, dtype=np.float64) * scale) / scale


def _fixed_point_bits(rays):
    """Bits below the point of the fixed-point grid: |Y| < 1 and sums of ``rays`` terms fit 52 bits."""
    return 51 - int(math.ceil(math.log2(rays + 1)))


def unoccluded_local_transfer(bands):
    """(bands**2,) float64: A_l Y_lm(+Z), the exact transfer of an open hemisphere about +Z."""
    return clamped_cosine_factors(bands) * sh_basis(np.array([[0.0, 0.0, 1.0]]), bands)[0]


class FixedDirectionTable:
    """The 'fibonacci' sampler's local directions and their fixed-point SH table.

    Attributes
    ----------
    directions : (rays, 3) float64, local frame (+Z is the normal).
    table : (rays, bands**2) float64, integers: round(Y_k(d) * 2^bits).
    unoccluded_gap : (bands**2,) float64, exact unoccluded transfer minus the
        set's unoccluded sum (the estimator's correction per unit visible fraction).
    scale : float, pi / rays * 2^-bits, turns table sums into transfer.
    """

    def __init__(self, rays, bands):
        bits = _fixed_point_bits(rays)
        # The set in Hilbert-curve order over the disk, not in the spiral's: the packet loop
        # traces 8 consecutive rays together and Embree answers close directions faster (1.17x
        # on the benchmark's rays, docs/NOTES-bake.md "The order of a point's rays"). The order
        # changes no bit of the transfer: its sums are exact (the fixed-point table).
        spiral = fibonacci_hemisphere(rays)
        ordered = spiral[hilbert_order(spiral[:, 0], spiral[:, 1])]
        self.grid_directions = round_to_direction_grid(ordered).astype(np.float32)
        # The SH table is taken at the directions actually traced (in the local frame).
        self.directions = self.grid_directions / np.linalg.norm(self.grid_directions, axis=1, keepdims=True)
        self.table = np.round(sh_basis(self.directions, bands) * 2.0 ** bits)
        self.scale = math.pi / rays * 2.0 ** -bits
        self.unoccluded_gap = unoccluded_local_transfer(bands) - self.table.sum(axis=0) * self.scale


class LocalToWorld:
    """Rotates per-vertex local transfer (frame columns t, b, n) into world coefficients.

    For a frame R (local -> world), the world function is g(w) = f(R^T w); it is
    band-limited, so its coefficients are pinv(Y(D)) g(D) for a fixed, well-spread
    set D of bands**2 + 2 Fibonacci directions (condition number <= 2.4 up to 5
    bands: the fit is exact, only rounding scales with it), and g(d_i) = Y(R^T d_i) . f.

    Every sum here runs along a short fixed axis of one point's own data (batched
    matmul over points, einsum without optimisation), never across points, so a
    point's result does not depend on which other points share its block; the
    chunking tests hold that.
    """

    def __init__(self, bands):
        self.bands = bands
        self.fit_directions = fibonacci_sphere(bands * bands + 2)
        self.projector = np.linalg.pinv(sh_basis(self.fit_directions, bands))   # (B^2, K)

    def __call__(self, local, frames):
        """local : (n, B^2) float64; frames : (n, 3, 3). Returns (n, B^2) float64."""
        count, k = local.shape[0], len(self.fit_directions)
        turned = np.matmul(self.fit_directions[None], frames)          # row i: (R^T d_i)^T
        basis = sh_basis(turned.reshape(-1, 3), self.bands).reshape(count, k, -1)
        values = np.einsum("pkb,pb->pk", basis, local)                 # g(d_i) per point
        return np.einsum("pk,bk->pb", values, self.projector)


def world_directions(frames, local):
    """(n * rays, 3) float32 world directions R l of local (rays, 3) shared or (n, rays, 3) per point.

    Component by component, each a sum of three (n, rays) products written into a
    strided view of the interleaved output: elementwise (a point's directions never
    depend on its block), float32 (what Embree takes), and with long inner loops.
    """
    n = frames.shape[0]
    rays = local.shape[-2]
    f = frames.astype(np.float32)
    l = np.asarray(local, dtype=np.float32)
    l = l[None] if l.ndim == 2 else l
    out = np.empty((n, rays, 3), dtype=np.float32)
    scratch = np.empty((n, rays), dtype=np.float32)
    for j in range(3):
        view = out[:, :, j]
        np.multiply(f[:, j, 0, None], l[..., 0], out=view)
        for k in (1, 2):
            np.multiply(f[:, j, k, None], l[..., k], out=scratch)
            np.add(view, scratch, out=view)
    return out.reshape(-1, 3)


def check_points_and_normals(points, normals):
    """float64 (n, 3) points and unit normals, or ValueError naming what is wrong."""
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise ValueError(f"points and normals must both be (n, 3), got {p.shape} and {n.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise ValueError("points or normals contain NaN or Inf")
    lengths = row_norms(n)
    if np.any(lengths < 1e-12):
        raise ValueError(f"{int(np.count_nonzero(lengths < 1e-12))} normals have zero length")
    return p, n / lengths[:, None]


class _BlockBaker:
    """Everything one block needs; shared read-only by the worker threads."""

    def __init__(self, points, normals, occluder, settings, first_index, spacing=None, inward=None,
                 face_normals=None, indices=None, surface_normals=None):
        self.points, self.normals, self.inward = points, normals, inward
        self.face_normals = face_normals
        self.indices, self.surface_normals = indices, surface_normals
        self.occluder, self.settings, self.first_index = occluder, settings, first_index
        # Points given without a mesh around them take the scene's diagonal as their spacing.
        self.spacing = np.full(points.shape[0], float(occluder.diagonal)) if spacing is None else spacing
        self.to_unit = occluder.to_unit        # required: a back end without it would get rays in the wrong frame
        self.bands = settings.bands
        self.gap = unoccluded_local_transfer(self.bands)
        self.to_world = LocalToWorld(self.bands)
        self._local = threading.local()
        if settings.sampler == "fibonacci":
            self.table = FixedDirectionTable(settings.rays, self.bands)
        else:
            self.bits = _fixed_point_bits(settings.rays)

    def local_directions(self, indices):
        """(n, rays, 3) per-point local directions of the random samplers (the fixed one uses self.table)."""
        s = self.settings
        if s.sampler == "stratified":
            return stratified_hemisphere(s.rays, s.seed, indices)
        return sobol_owen_hemisphere(s.rays, s.seed, indices)

    def scratch(self, points):
        """This thread's reusable ray buffers for ``points`` points.

        Fresh multi-megabyte arrays per block cost page faults comparable to the
        numpy work itself; each worker thread keeps its own buffers instead.
        """
        rays = self.settings.rays
        buffers = getattr(self._local, "buffers", None)
        if buffers is None or buffers[0].shape[0] < points:
            buffers = (np.empty((points, rays, 4), dtype=np.float32),    # origins, padded to 16 bytes
                       np.empty((points, rays, 3), dtype=np.float32),    # directions
                       np.empty((points, rays), dtype=np.float64))       # visibility 0/1
            self._local.buffers = buffers
        return [b[:points] for b in buffers]

    def lifts(self, centred, start, stop):
        """(n,) float64 world lengths each point [start, stop) is lifted along its normal.

        The larger of RAY_OFFSET_FRACTION of its spacing and FLOAT32_OFFSET_ULPS float32
        ulps of its largest coordinate in the back end's frame (``centred`` (n, 3) is
        the point minus the scene's centre). Elementwise, so chunking changes no bit;
        the ulp floor is measured in the unit frame, so a power-of-two scale neither.
        """
        s = self.settings
        unit_magnitude = (row_max(np.abs(centred)) * self.to_unit).astype(np.float32)
        floor = s.offset_ulps * np.spacing(unit_magnitude).astype(np.float64) / self.to_unit
        return np.maximum(s.offset_fraction * self.spacing[start:stop], floor)

    def nudges(self, lift, start, stop):
        """(n, 3) float64: each origin's move towards the centre of its own faces (Cycles' bake nudge).

        As far as the lift, or the whole way to the centre when that is nearer: then an
        origin on a mesh's border lies inside its own faces by as much as it lies above
        them, so a separate mesh meeting them at the border (a wall on a floor, at more
        than 45 degrees) is in front of it, not level with it (core/bake/geometry.py:
        towards_own_faces). Elementwise, and exact under power-of-two scales.
        """
        inward = self.inward[start:stop]
        length = row_norms(inward)
        step = np.divide(np.minimum(length, lift), length, out=np.zeros_like(length), where=length > 0)
        return inward * step[:, None]

    def trace(self, start, stop):
        """Visibility (n, rays) float64 0/1, frames and local directions of points [start, stop)."""
        s = self.settings
        count = stop - start
        indices = (self.indices[start:stop] if self.indices is not None else
                   np.arange(self.first_index + start, self.first_index + stop, dtype=np.int64))
        normals = self.normals[start:stop]
        frames = random_azimuth_frames(normals, s.seed, indices)
        origins, directions, visible = self.scratch(count)
        # Each point's lifted origin, repeated over its rays as one 16-byte item, in the
        # back end's frame: centred and scaled by a power of two (raytrace/triangle_scene.py).
        centred = self.points[start:stop] - self.occluder.centre
        lift = self.lifts(centred, start, stop)
        # Along the geometric normal of the point's own faces where known (as Cycles
        # offsets along Ng): a shading normal may point below the surface.
        up = normals if self.face_normals is None else self.face_normals[start:stop]
        moved = centred + up * lift[:, None]
        if self.inward is not None:
            moved += self.nudges(lift, start, stop)
        lifted = np.zeros((count, 4), dtype=np.float32)
        lifted[:, :3] = moved * self.to_unit
        origins.view(np.complex128)[..., 0][:] = lifted.view(np.complex128)
        if s.sampler == "fibonacci":
            # One exact float32 product per point (DIRECTION_GRID_BITS): R l for every fixed l.
            grid_frames = np.ascontiguousarray(round_to_direction_grid(frames).astype(np.float32).transpose(0, 2, 1))
            np.matmul(self.table.grid_directions[None], grid_frames, out=directions)
            local = self.table.directions
        else:
            local = self.local_directions(indices)
            directions[:] = world_directions(frames, local).reshape(count, s.rays, 3)
        if self.surface_normals is not None:
            self.pass_own_surface(origins, directions, centred, lift, start, stop)
        blocked = self.occluder.occluded(origins.reshape(-1, 4)[:, :3], directions.reshape(-1, 3))
        blocked = blocked.reshape(count, s.rays)
        if self.face_normals is not None:
            blocked |= self.below_own_faces(directions, start, stop)
        np.logical_not(blocked, out=visible, casting="unsafe")
        return visible, frames, local

    def pass_own_surface(self, origins, directions, centred, lift, start, stop):
        """Start the rays that head below a point's own surface just below it (in place).

        A perturbed (normal-mapped) shading normal's hemisphere dips below the face; Cycles'
        AO bake into an image traces such rays through the face they start on (it skips
        its own primitive), so they are blocked only by what lies beyond it (measured,
        docs/NOTES-texels.md: an open plane with a 60-degree tilted normal map has Cycles
        AO 1.00, and 0.76 over a floor). Per point and per ray, so chunking changes no bit.
        """
        ng = self.surface_normals[start:stop]
        below = np.einsum("prj,pj->pr", directions, ng.astype(np.float32)) < 0
        if not np.any(below):
            return
        lowered = centred - ng * lift[:, None]
        if self.inward is not None:
            lowered += self.nudges(lift, start, stop)
        rows, rays = np.nonzero(below)
        origins[rows, rays, :3] = (lowered * self.to_unit).astype(np.float32)[rows]

    def below_own_faces(self, directions, start, stop):
        """(n, rays) bool: rays that leave below the plane of the point's own faces.

        Cycles' AO samples the hemisphere of the shading normal N and darkens a ray
        that leaves below the geometric surface Ng (its own triangle blocks it); where
        a vertex normal departs from its faces (scans, custom normals) such a ray would
        otherwise see the space under the surface. Per point (a float32 dot product
        with its own face normal), so chunking changes no bit.
        """
        g = self.face_normals[start:stop].astype(np.float32)[:, :, None]
        return np.matmul(directions, g)[:, :, 0] <= 0.0

    def bake(self, start, stop):
        """(stop - start, bands**2) float64 world transfer of points [start, stop)."""
        visible, frames, local = self.trace(start, stop)
        fraction = visible.sum(axis=1, keepdims=True) / self.settings.rays   # an exact integer sum
        if self.settings.sampler == "fibonacci":
            # Integer-valued table and 0/1 mask: the product is exact, blocked any way.
            local_t = (visible @ self.table.table) * self.table.scale + fraction * self.table.unoccluded_gap
            return self.to_world(local_t, frames)
        # Per-point directions: project in the local frame too (the basis of local
        # directions; the gap is per point), then rotate.
        rays = self.settings.rays
        basis = np.round(sh_basis(local.reshape(-1, 3), self.bands) * 2.0 ** self.bits)
        basis = basis.reshape(stop - start, rays, -1)
        scale = math.pi / rays * 2.0 ** -self.bits
        sums = np.einsum("pr,prk->pk", visible, basis) * scale
        gaps = self.gap[None, :] - basis.sum(axis=1) * scale
        return self.to_world(sums + fraction * gaps, frames)


def block_ranges(count, points_per_block):
    """[(start, stop), ...]: points [0, count) in blocks of ``points_per_block`` (the last may be short)."""
    return [(a, min(count, a + points_per_block)) for a in range(0, count, points_per_block)]


class _BlockRunner:
    """Runs a bake's blocks into ``out``, serially or in threads, stopping at a cancel or the first error.

    A block already inside Embree cannot be interrupted; every block not yet started is
    dropped as soon as any block fails, the progress callback raises, or ``should_cancel``
    says so (``stopped`` is set and each block checks it before it starts).
    """

    def __init__(self, baker, out, progress, should_cancel):
        self.baker, self.out = baker, out
        self.progress, self.should_cancel = progress, should_cancel
        self.done = 0
        self.cancelled = False
        self.stopped = threading.Event()
        self._lock = threading.Lock()

    def run_block(self, block):
        if self.stopped.is_set():
            return
        if self.should_cancel is not None and self.should_cancel():
            self.cancelled = True
            self.stopped.set()
            return
        start, stop = block
        try:
            self.out[start:stop] = self.baker.bake(start, stop)
        except BaseException:
            self.stopped.set()          # the other workers start nothing more
            raise
        with self._lock:
            self.done += stop - start

    def report(self):
        if self.progress is not None:
            self.progress(self.done, self.out.shape[0])

    def serially(self, blocks):
        for block in blocks:
            self.run_block(block)
            self.report()
            if self.stopped.is_set():
                break

    def threaded(self, blocks, workers):
        # At most QUEUED_BLOCKS_PER_WORKER blocks per worker are submitted ahead of the
        # one whose result is awaited: the workers never idle, and at an error (a
        # block's, or the progress callback's, which runs here) only those few are
        # cancelled or, if already running, finished, never the rest of the bake.
        queue, ahead = collections.deque(), iter(blocks)
        # Our threads already fill the cores: BLAS threads would only spin against them.
        with single_threaded_blas(), ThreadPoolExecutor(max_workers=workers) as pool:
            try:
                for block in itertools.islice(ahead, QUEUED_BLOCKS_PER_WORKER * workers):
                    queue.append(pool.submit(self.run_block, block))
                while queue:
                    queue.popleft().result()
                    self.report()
                    for block in itertools.islice(ahead, 1):
                        queue.append(pool.submit(self.run_block, block))
            except BaseException:
                self.stopped.set()
                for future in queue:
                    future.cancel()
                raise


def bake_transfer(points, normals, occluder, settings, first_index=0, rays_per_block=DEFAULT_RAYS_PER_BLOCK,
                  workers=None, progress=None, should_cancel=None, spacing=None, inward=None, face_normals=None,
                  indices=None, surface_normals=None):
    """Transfer vectors of surface points.

    Parameters
    ----------
    points : (n, 3) float, world-space positions.
    normals : (n, 3) float, world-space normals (normalised here; zero is an error).
    occluder : an occlusion back end (raytrace/): ``centre`` (3,) float64,
        ``diagonal`` float and ``to_unit`` (a power of two) of its scene, and
        ``occluded(origins, directions)`` taking (m, 3) float32 arrays in the frame
        (x - centre) * to_unit and returning (m,) bool, True where a ray is blocked.
    settings : TransferSettings.
    first_index : global index of points[0], so that a chunk of a larger bake draws
        the same random numbers as the whole bake.
    workers : threads tracing blocks at once (default: the CPU count). Embree and
        numpy's large operations release the GIL.
    progress : optional callable(points_done, points_total), called between blocks.
    should_cancel : optional callable() -> bool, checked between blocks; True raises
        BakeCancelled.
    spacing : optional (n,) float, each point's local scale (the mean edge length
        around its vertex, core/bake/geometry.py: vertex_spacing); the ray lift is
        RAY_OFFSET_FRACTION of it (with a float32 floor). Default: the scene's
        diagonal, for points that lie on no mesh.
    inward : optional (n, 3) float, from each point towards the centre of its own faces in
        its tangent plane (core/bake/geometry.py: towards_own_faces); each ray origin moves
        along it by up to its lift, so no origin sits on a seam with a separate mesh.
    face_normals : optional (n, 3) float, unit mean geometric normal of each point's own
        faces (core/bake/geometry.py: own_face_normals): the lift goes along it, and rays
        that leave below its plane count as blocked, as in Cycles' AO bake.
    indices : optional (n,) int64 global indices of the points (instead of first_index +
        0 .. n - 1), for points that are not numbered contiguously (texels: a function of
        their pixel, core/texels/texel_points.py).
    surface_normals : optional (n, 3) unit normals of the faces the points lie on, for
        shading normals that differ from them (normal maps): rays heading below the face
        start just below it, as Cycles' image bake traces them through the face they
        leave (instead of face_normals' blocking).
    Returns
    -------
    (n, bands**2) float64, Blender world frame.
    """
    points, normals = check_points_and_normals(points, normals)
    count = points.shape[0]
    out = np.empty((count, settings.bands ** 2), dtype=np.float64)
    if count == 0:
        return out
    if spacing is not None:
        spacing = np.asarray(spacing, dtype=np.float64).reshape(-1)
        if spacing.shape[0] != count or not np.all(np.isfinite(spacing) & (spacing >= 0)):
            raise ValueError(f"spacing must be ({count},) finite and >= 0")
    if inward is not None:
        inward = np.asarray(inward, dtype=np.float64).reshape(-1, 3)
        if inward.shape[0] != count or not np.all(np.isfinite(inward)):
            raise ValueError(f"inward must be ({count}, 3) and finite")
    if face_normals is not None:
        face_normals = np.asarray(face_normals, dtype=np.float64).reshape(-1, 3)
        if face_normals.shape[0] != count or not np.all(np.isfinite(face_normals)):
            raise ValueError(f"face_normals must be ({count}, 3) and finite")
    if indices is not None:
        indices = np.asarray(indices, dtype=np.int64).reshape(-1)
        if indices.shape[0] != count:
            raise ValueError(f"{indices.shape[0]} indices for {count} points")
    if surface_normals is not None:
        surface_normals = np.asarray(surface_normals, dtype=np.float64).reshape(count, 3)
    baker = _BlockBaker(points, normals, occluder, settings, first_index, spacing, inward, face_normals, indices,
                        surface_normals)
    blocks = block_ranges(count, max(1, rays_per_block // settings.rays))
    workers = max(1, min(workers or os.cpu_count() or 1, len(blocks)))
    runner = _BlockRunner(baker, out, progress, should_cancel)
    if workers == 1:
        runner.serially(blocks)
    else:
        runner.threaded(blocks, workers)
    if runner.cancelled:
        raise BakeCancelled("bake cancelled")
    if not np.all(np.isfinite(out)):
        raise FloatingPointError("the bake produced NaN or Inf transfer values")
    return out

"""The last diffuse bounce gathered at points outside the ray scene's vertices (texel samples). No bpy use.

A texel bake with N bounces (``bake --target texels --bounces N``) needs, at each texel
sample x, the total transfer with N bounces:

    T_total,c(x) = T^0(x) + sum over x's hitting rays of rho_c(h) / rays  T^(N-1)_total,c(h)

(core/bake/bounces.py's bounce, one level up): the direct transfer T^0 of x, plus one gather
over x's own shadow-pass rays of what the hit triangle's vertices carry with N - 1 bounces
(their direct transfer and bounces 1 .. N-1, GatherSources.total, read barycentrically at
the hit, the back twins' on a back-face hit). Gathering the hits' total once gives all of
x's bounces 1 .. N at once: the gather is linear, so its bounce b is the gather of the
vertices' bounce b - 1 (the per-bounce energy is gathered from GatherSources.energy so).

One trace per block gives both parts (the shadow pass's rays as intersect queries), so
the direct part is bake_transfer's for the same indices, bit for bit, and the random
numbers hash each sample's own index: the same bits in any tiling and thread count.
"""

import numpy as np

from .bounces import _GatherBaker, _RecordingTracer, _SourceColumns, _run_blocks
from .transfer import DEFAULT_RAYS_PER_BLOCK, check_points_and_normals


class PointBounces:
    """What gather_at_points gives for n points.

    direct : (n, k) float64, the shadowed direct transfer (bake_transfer's, bit for bit).
    total : (n, k, 3) float64, direct + the gathered bounces, per channel.
    energy : (bounces + 1, n, 3) float64, T_0 of the direct transfer and of each bounce.
    """

    def __init__(self, direct, total, energy):
        self.direct, self.total, self.energy = direct, total, energy


def gather_at_points(positions, normals, intersector, settings, sources, albedo, indices,
                     rays_per_block=DEFAULT_RAYS_PER_BLOCK, workers=None, should_cancel=None, **geometry):
    """Direct transfer and one gather of ``sources`` at points (see the module's docstring).

    positions, normals : (n, 3) float64 world-space points and their (shading) normals.
    intersector : the back end with ``intersect`` over the ray scene ``sources`` describes.
    settings : core.bake.transfer.TransferSettings; sources : core.bake.bounces.GatherSources
        (bake_with_bounces(..., all_rows=True).sources); albedo : SurfaceAlbedo of the ray scene.
    indices : (n,) int64 global indices of the points (their random numbers).
    geometry : bake_transfer's per-point spacing (n,), inward (n, 3), face_normals (n, 3),
        surface_normals (n, 3), passed through.
    Returns PointBounces.
    """
    positions, normals = check_points_and_normals(positions, normals)
    count, k = positions.shape[0], settings.bands ** 2
    layers = sources.energy.shape[0]
    if count == 0:
        return PointBounces(np.zeros((0, k)), np.zeros((0, k, 3)), np.zeros((layers + 1, 0, 3)))
    geometry = {name: np.asarray(value, dtype=np.float64) for name, value in geometry.items() if value is not None}
    baker = _GatherBaker(positions, normals, _RecordingTracer(intersector), settings, 0,
                         indices=np.asarray(indices, dtype=np.int64).reshape(count), **geometry)
    size = sources.total.shape[0]
    # (rows, layers, 3): each row's T_0 per bounce layer, gathered with the same weights as the total.
    # Both laid out once for every block's gather (core/bake/bounces.py _SourceColumns).
    layer_source = _SourceColumns(sources.energy.transpose(1, 0, 2))
    total_source = _SourceColumns(sources.total)

    def work(start, stop):
        direct, matrix = baker.direct_and_matrix(start, stop, size, sources.front, sources.back, albedo)
        return direct, matrix.apply(total_source), matrix.apply(layer_source)

    blocks = _run_blocks(count, settings.rays, rays_per_block, workers, work, should_cancel)
    direct = np.concatenate([b[0] for b in blocks])
    total = direct[:, :, None] + np.concatenate([b[1] for b in blocks])
    gathered = np.concatenate([b[2] for b in blocks]).transpose(1, 0, 2)              # (layers, n, 3)
    energy = np.concatenate([np.repeat(direct[None, :, 0, None], 3, axis=2), gathered])
    if not np.all(np.isfinite(total)):
        raise FloatingPointError("the bounce gather produced NaN or Inf transfer values")
    return PointBounces(direct, total, energy)

"""A mesh-aware neighbour filter for baked transfer (``bake --denoise``). No bpy use.

A vertex's transfer from R rays carries noise; its mesh neighbours, traced with
their own independent ray rotations, see nearly the same hemisphere where the
transfer is smooth. Each pass replaces a traced point's transfer (all B^2
coefficients, world space) by a weighted mean over itself and its one-ring
neighbours (the points it shares a triangle with), with weights

    w_ij = exp(-|p_i - p_j|^2 / (2 h_i^2))            distance, h_i its one-ring's mean edge
         * max(0, n_i . n_j)^NORMAL_EXPONENT           normals agree: creases survive
         * exp(-(AO_i - AO_j)^2 / (2 (s_i^2 + s_j^2)))  values agree within the noise

and w_ii = 1. The last factor is what lets contact shadows survive: s_i^2 =
c^2 a_i (1 - a_i) / R is the variance of a binomial AO estimate with a_i its AO,
scaled by c = NOISE_SCALE (the Fibonacci set's error is a fraction of the binomial
one), plus a floor; neighbours that differ by much more than the noise are signal
and get little weight. Passes (PASSES) widen the
neighbourhood to about two rings. Corners across a hard edge are different traced
points and share no triangle, so the filter never mixes across it.

Sums run in a fixed order (bincount over a sorted pair list), so the result does
not depend on threads or chunking.
"""

import numpy as np

from .transfer import AO_NORMALISER

#: Normal agreement exponent: neighbours 20 degrees apart keep 37 % weight, 45 degrees 0.4 %.
NORMAL_EXPONENT = 16

#: Filter passes over the one-ring (two reach about two rings, and blur detail: docs/NOTES-surface.md).
PASSES = 1

#: Floor of the AO noise variance, so that fully open or fully shut points (variance 0
#: by the binomial formula) still average with neighbours that agree to ~0.001.
NOISE_VARIANCE_FLOOR = 1e-6

#: c, the Fibonacci set's AO error as a fraction of a binomial estimate's: measured 0.2-0.3
#: (Suzanne at 64 and 256 rays against 4096); 0.3 is the value the sweep in
#: docs/NOTES-surface.md keeps (a larger c smooths more and blurs detail).
NOISE_SCALE = 0.3


def one_ring_pairs(triangle_points, count):
    """(i, j) int64 arrays: every ordered pair of distinct traced points sharing a triangle, sorted, once each.

    triangle_points : (t, 3) int, the traced point of each triangle corner (-1: none).
    """
    corners = np.asarray(triangle_points, dtype=np.int64).reshape(-1, 3)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    i = np.concatenate([a, a, b, b, c, c])             # every ordered pair of a triangle's corners
    j = np.concatenate([b, c, a, c, a, b])
    keep = (i >= 0) & (j >= 0) & (i != j)
    keys = np.unique(i[keep] * count + j[keep])
    return keys // count, keys % count


def denoise_transfer(per_point, positions, normals, triangle_points, rays, passes=PASSES, noise_scale=NOISE_SCALE):
    """Filtered transfer of traced points.

    per_point : (p, k) float, transfer; positions, normals : (p, 3) float (unit normals).
    triangle_points : (t, 3) int, the traced point of each triangle corner (-1: none).
    rays : rays per point of the bake (the noise scale).
    Returns (p, k) float64.
    """
    t = np.array(per_point, dtype=np.float64)
    if t.shape[0] == 0:
        return t
    i, j = one_ring_pairs(triangle_points, t.shape[0])
    return neighbour_filter(t, positions, normals, i, j, rays, passes, noise_scale)


def neighbour_filter(per_point, positions, normals, i, j, rays, passes=PASSES, noise_scale=NOISE_SCALE, spacing=None):
    """The filter of the module's docstring over given neighbour pairs: (p, k) float64.

    per_point : (p, k) float, transfer (column 0 is T_0, whose AO sets the noise); positions,
    normals : (p, 3) float (unit normals). i, j : (m,) int, every ordered pair of neighbours
    (both (i, j) and (j, i)), sorted by i then j: the sums run in that order, so the result does not
    depend on threads or chunking. spacing : (p,) float, each point's h_i; default the mean
    distance from i to its neighbours (a mesh's one-ring). rays : rays per point of the bake (the
    noise scale).
    """
    t = np.array(per_point, dtype=np.float64)
    count = t.shape[0]
    if count == 0:
        return t
    distance2 = _pair_sums(positions, i, j, np.subtract, square=True)
    if spacing is None:
        ring = np.bincount(i, minlength=count)
        spacing = np.bincount(i, weights=np.sqrt(distance2), minlength=count) / np.maximum(ring, 1)
    h2 = np.maximum(np.asarray(spacing, dtype=np.float64)[i] ** 2, 1e-300)
    agreement = _pair_sums(normals, i, j, np.multiply)
    geometric = np.exp(-distance2 / (2.0 * h2)) * np.maximum(0.0, agreement) ** NORMAL_EXPONENT
    for _ in range(passes):
        ao = np.clip(t[:, 0] / AO_NORMALISER, 0.0, 1.0)
        variance = noise_scale ** 2 * ao * (1.0 - ao) / float(rays) + NOISE_VARIANCE_FLOOR
        weights = geometric * np.exp(-(ao[i] - ao[j]) ** 2 / (2.0 * (variance[i] + variance[j])))
        total = 1.0 + np.bincount(i, weights=weights, minlength=count)
        out = t.copy()
        columns = np.ascontiguousarray(t.T)        # each coefficient contiguous: a fast gather by j
        for column in range(t.shape[1]):
            out[:, column] += np.bincount(i, weights=weights * columns[column][j], minlength=count)
        t = out / total[:, None]
    return t


def _pair_sums(vectors, i, j, combine, square=False):
    """(m,) float64: sum over x, y, z of combine(v[i], v[j]) (squared with ``square``), for (p, 3) ``vectors``.

    Component by component, in x, y, z order: the same operations, in the same order, as
    np.sum(combine(v[i], v[j]) ** 2, axis=1) (held equal bit for bit in tests/core/test_denoise.py),
    without its slow reduction over an axis of 3 and its (m, 3) temporaries (4x faster).
    """
    components = np.ascontiguousarray(np.asarray(vectors, dtype=np.float64).T)
    total = None
    for axis in range(3):
        value = combine(components[axis][i], components[axis][j])
        if square:
            value *= value
        total = value if total is None else np.add(total, value, out=total)
    return total


def denoise_mesh_transfer(per_point, mesh, samples, rays):
    """denoise_transfer for one mesh's traced points (core/bake/trace_points.py's SamplePoints).

    mesh : world-space arrays with triangles (t, 3) and triangle_corners (t, 3).
    """
    from .surface_error import triangle_elements
    elements = triangle_elements(samples.domain, mesh.triangles, mesh.triangle_corners)
    return denoise_transfer(per_point, samples.positions, samples.normals, samples.element_to_point[elements], rays)

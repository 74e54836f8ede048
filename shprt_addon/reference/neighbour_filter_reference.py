"""The neighbour filter of core/bake/denoise.py written the obvious way. No bpy use.

Every pair's figures straight from the module docstring's formulas on (m, 3) gathered rows,
np.sum over the components, each coefficient's neighbour sum by bincount over the pairs in
their sorted order: the fast path must give these bits exactly (tests/core/test_denoise.py),
so its component-by-component sums can be trusted to change nothing.
"""

import numpy as np

from ..core.bake.denoise import NOISE_SCALE, NOISE_VARIANCE_FLOOR, NORMAL_EXPONENT, PASSES
from ..core.bake.transfer import AO_NORMALISER


def reference_neighbour_filter(per_point, positions, normals, i, j, rays, passes=PASSES, noise_scale=NOISE_SCALE,
                               spacing=None):
    """(p, k) float64, as core/bake/denoise.py's neighbour_filter (same arguments)."""
    t = np.array(per_point, dtype=np.float64)
    count = t.shape[0]
    if count == 0:
        return t
    p = np.asarray(positions, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    distance2 = np.sum((p[i] - p[j]) ** 2, axis=1)
    if spacing is None:
        ring = np.bincount(i, minlength=count)
        spacing = np.bincount(i, weights=np.sqrt(distance2), minlength=count) / np.maximum(ring, 1)
    h2 = np.maximum(np.asarray(spacing, dtype=np.float64)[i] ** 2, 1e-300)
    geometric = np.exp(-distance2 / (2.0 * h2)) * np.maximum(0.0, np.sum(n[i] * n[j], axis=1)) ** NORMAL_EXPONENT
    for _ in range(passes):
        ao = np.clip(t[:, 0] / AO_NORMALISER, 0.0, 1.0)
        variance = noise_scale ** 2 * ao * (1.0 - ao) / float(rays) + NOISE_VARIANCE_FLOOR
        weights = geometric * np.exp(-(ao[i] - ao[j]) ** 2 / (2.0 * (variance[i] + variance[j])))
        total = 1.0 + np.bincount(i, weights=weights, minlength=count)
        out = t.copy()
        for column in range(t.shape[1]):
            out[:, column] += np.bincount(i, weights=weights * t[j, column], minlength=count)
        t = out / total[:, None]
    return t

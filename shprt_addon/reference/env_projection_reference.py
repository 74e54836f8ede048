"""Slow reference for :func:`shprt_addon.core.env.projection.project_equirect`. No bpy use."""

import numpy as np

from ..core.env.equirect import equirect_column_azimuth_edges, equirect_row_elevation_edges
from ..core.sh.basis import sh_basis

#: Gauss-Legendre nodes per texel side: the texel integrand is smooth and slowly
#: varying (a polynomial of degree <= bands + 1 in sin and cos), so 6 x 6 nodes
#: integrate it to rounding error for bands <= 5.
NODES_PER_SIDE = 6


def project_equirect_by_texel_quadrature(pixels, bands):
    """Integrate L Y cos(e) over every texel with 2-D Gauss quadrature, texel by texel row.

    pixels : (h, w, c >= 3) float. Returns (bands**2, 3) float64. No separability,
    no blocks of rows: a plain double sum over texels and nodes.
    """
    pixels = np.asarray(pixels, dtype=np.float64)
    h, w = pixels.shape[:2]
    e_edges, p_edges = equirect_row_elevation_edges(h), equirect_column_azimuth_edges(w)
    nodes, weights = np.polynomial.legendre.leggauss(NODES_PER_SIDE)
    total = np.zeros((bands * bands, 3))
    for row in range(h):
        e0, e1 = e_edges[row], e_edges[row + 1]
        es = 0.5 * (e0 + e1) + 0.5 * (e1 - e0) * nodes
        for col in range(w):
            p1, p0 = p_edges[col], p_edges[col + 1]
            ps = 0.5 * (p0 + p1) + 0.5 * (p1 - p0) * nodes
            ee, pp = np.meshgrid(es, ps, indexing="ij")
            dirs = np.stack([np.cos(ee) * np.cos(pp), np.cos(ee) * np.sin(pp), np.sin(ee)], -1)
            wts = (np.outer(weights, weights) * np.cos(ee)).ravel() * 0.25 * (e1 - e0) * (p1 - p0)
            integral = sh_basis(dirs.reshape(-1, 3), bands).T @ wts
            total += np.outer(integral, pixels[row, col, :3])
    return total

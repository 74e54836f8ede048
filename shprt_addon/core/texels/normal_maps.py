"""Tangent-space normal maps, as Blender's Normal Map node reads them. No bpy use.

The node (tangent space, strength s) takes the image's colour c (linear, Non-Color),
the tangent-space normal t = 2c - 1, the interpolated shading normal N and the UV
map's tangent T with its bitangent sign (mesh.calc_tangents: per corner,
MikkTSpace), and makes B = sign (N x T) and the perturbed normal
normalize(t_x T + t_y B + t_z N), then mixes: normalize(N + s (perturbed - N)).
Images are sampled bilinearly with repeat, pixel centres at (i + 1/2) / w, as
Cycles' Linear interpolation does.
"""

import numpy as np


def sample_bilinear(pixels, uv):
    """(n, c) float64: image pixels (h, w, c) (row 0 at v = 0) at uv (n, 2), bilinear, repeating."""
    pixels = np.asarray(pixels)
    h, w = pixels.shape[:2]
    x = np.asarray(uv[:, 0], dtype=np.float64) * w - 0.5
    y = np.asarray(uv[:, 1], dtype=np.float64) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    xi, yi = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = xi % w, (xi + 1) % w
    ya, yb = yi % h, (yi + 1) % h
    top = pixels[ya, xa] * (1 - fx) + pixels[ya, xb] * fx
    bottom = pixels[yb, xa] * (1 - fx) + pixels[yb, xb] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float64)


def perturbed_normals(normals, tangents, signs, colours, strength=1.0):
    """(n, 3) unit perturbed normals.

    normals : (n, 3) unit interpolated shading normals; tangents : (n, 3) interpolated
    tangents (orthogonalised against N here); signs : (n,) bitangent signs (+-1);
    colours : (n, 3) the normal map's linear RGB at each point; strength : the node's.
    """
    n = np.asarray(normals, dtype=np.float64)
    t = np.asarray(tangents, dtype=np.float64)
    length = np.linalg.norm(t, axis=1, keepdims=True)
    b = np.sign(np.where(np.asarray(signs) == 0, 1.0, signs))[:, None] * np.cross(n, t)
    ts = 2.0 * np.asarray(colours, dtype=np.float64)[:, :3] - 1.0
    p = ts[:, :1] * t + ts[:, 1:2] * b + ts[:, 2:3] * n
    p = p / np.maximum(np.linalg.norm(p, axis=1, keepdims=True), 1e-300)
    mixed = n + max(float(strength), 0.0) * (p - n)
    lengths = np.linalg.norm(mixed, axis=1, keepdims=True)
    # Where tangents vanish (no UV area) the perturbation is undefined: keep N.
    return np.where((length > 1e-12) & (lengths > 1e-12), mixed / np.maximum(lengths, 1e-300), n)

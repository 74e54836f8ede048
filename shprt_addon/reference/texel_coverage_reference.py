"""Slow, obvious texel coverage: per texel, per triangle, clip the triangle to the square and look.

The reference for core/texels/coverage.py: Sutherland-Hodgman clipping of each UV
triangle to each texel square (touching = clipped area above zero), and the nearest
point of a triangle found edge by edge in plain Python. Small grids only.
"""

import math

import numpy as np


def _clip(polygon, inside, cut):
    out = []
    for i, p in enumerate(polygon):
        q = polygon[(i + 1) % len(polygon)]
        if inside(p):
            out.append(p)
            if not inside(q):
                out.append(cut(p, q))
        elif inside(q):
            out.append(cut(p, q))
    return out


def clipped_area(triangle, x, y):
    """Area of triangle [(px, py) x3] inside the square [x, x + 1] x [y, y + 1]."""
    poly = [tuple(p) for p in triangle]
    for axis, bound, keep_above in ((0, x, True), (0, x + 1, False), (1, y, True), (1, y + 1, False)):
        def inside(p, axis=axis, bound=bound, keep_above=keep_above):
            return p[axis] >= bound if keep_above else p[axis] <= bound

        def cut(p, q, axis=axis, bound=bound):
            t = (bound - p[axis]) / (q[axis] - p[axis])
            return (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]))
        poly = _clip(poly, inside, cut)
        if not poly:
            return 0.0
    return 0.5 * abs(sum(poly[i][0] * poly[(i + 1) % len(poly)][1] - poly[(i + 1) % len(poly)][0] * poly[i][1]
                         for i in range(len(poly))))


def closest_point(triangle, point):
    """(barycentrics (3,), distance) of the point of the triangle nearest ``point``."""
    (ax, ay), (bx, by), (cx, cy) = triangle
    px, py = point
    area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    l0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / area
    l1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / area
    l2 = 1.0 - l0 - l1
    if min(l0, l1, l2) >= 0:
        return np.array([l0, l1, l2]), 0.0
    best = None
    for i in range(3):
        a, b = triangle[i], triangle[(i + 1) % 3]
        ex, ey = b[0] - a[0], b[1] - a[1]
        t = min(1.0, max(0.0, ((px - a[0]) * ex + (py - a[1]) * ey) / (ex * ex + ey * ey)))
        d = math.hypot(a[0] + t * ex - px, a[1] + t * ey - py)
        if best is None or d < best[1]:
            bary = np.zeros(3)
            bary[i], bary[(i + 1) % 3] = 1.0 - t, t
            best = (bary, d)
    return best


def reference_samples(uv_triangles, width, height, offsets):
    """{texel flat index: [(sample number, triangle, barycentrics (3,))]} by brute force.

    offsets : (K, 2) sample points in the unit square (core/texels/coverage.py: sample_offsets);
    a texel touched by one triangle is sampled at its centre only.
    """
    tris = [np.asarray(t, dtype=np.float64) * [width, height] for t in uv_triangles]
    result = {}
    for y in range(height):
        for x in range(width):
            touching = [i for i, t in enumerate(tris) if abs((t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                                                              - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0])) > 2e-12
                        and clipped_area(t, x, y) > 1e-12]
            if not touching:
                continue
            points = [(0.5, 0.5)] if len(touching) == 1 else [tuple(o) for o in offsets]
            samples = []
            for number, (ox, oy) in enumerate(points):
                found = [(closest_point(tris[i], (x + ox, y + oy)), i) for i in touching]
                (bary, _), tri = min(found, key=lambda f: (f[0][1], f[1]))
                samples.append((number, tri, bary))
            result[y * width + x] = samples
    return result

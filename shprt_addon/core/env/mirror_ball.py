"""Blender's mirror-ball environment convention and exact texel solid angles. No bpy use.

Cycles' ``mirrorball_to_direction``: the image is a chrome ball seen from -Y,
looking along +Y. For texture coordinates (u, v), v from the bottom, the ball's
normal is n = (2u - 1, -s, 2v - 1) with s = sqrt(1 - n_x^2 - n_z^2), and the
direction reflected about it is

    d = (2 s n_x, 1 - 2 s^2, 2 s n_z)

so the image centre looks along -Y (back at the viewer) and the rim along +Y.

The map has a constant Jacobian: with r = sin(theta / 2) the disk radius and theta
the angle from -Y, d(omega) = sin(theta) d(theta) d(phi) = 4 r dr d(phi) = 4 dA.
So a texel's exact solid angle is 4 times the area (in the unit-disk coordinates
x = 2u - 1, z = 2v - 1) of the part of the texel inside the disk; texels outside
the disk are not part of the environment.
"""

import numpy as np


def mirror_ball_directions(width, height):
    """(height, width, 3) float64 directions of texel centres (row 0 at the bottom).

    Texel centres outside the unit disk get the direction +Y (the rim's direction);
    their solid angle from :func:`mirror_ball_texel_solid_angles` is what matters.
    """
    nx = (2.0 * (np.arange(width, dtype=np.float64) + 0.5) / width - 1.0)[None, :]
    nz = (2.0 * (np.arange(height, dtype=np.float64) + 0.5) / height - 1.0)[:, None]
    s = np.sqrt(np.clip(1.0 - nx * nx - nz * nz, 0.0, None))
    out = np.empty((height, width, 3), dtype=np.float64)
    out[..., 0] = 2.0 * s * nx
    out[..., 1] = 1.0 - 2.0 * s * s
    out[..., 2] = 2.0 * s * nz
    return out


def _area_left_of_and_below(xs, ys):
    """Area of {(x, y) in the unit disk : x <= X, y <= Y}, elementwise for arrays X, Y.

    Integrates clamp(Y, -s(x), s(x)) + s(x), s(x) = sqrt(1 - x^2), over x <= X in
    closed form with F(x) = integral of s = (x s(x) + asin x) / 2.
    """
    x = np.clip(xs, -1.0, 1.0)
    y = np.clip(ys, -1.0, 1.0)
    c = np.sqrt(1.0 - y * y)        # |x| <= c is where the chord is cut by y = Y

    def f(t):
        return 0.5 * (t * np.sqrt(np.clip(1.0 - t * t, 0.0, None)) + np.arcsin(t))

    sign = np.sign(y)
    # integral over [-1, X] of clamp(Y, -s, s): sign(Y) s outside [-c, c], Y inside.
    left = sign * (f(np.minimum(x, -c)) - f(-1.0))
    middle = y * (np.clip(x, -c, c) + c)
    right = sign * (f(np.maximum(x, c)) - f(c))
    # plus the integral of s over [-1, X] (the part of the chord below y = 0 ... -s).
    return left + middle + right + (f(x) - f(-1.0))


def disk_area_in_rectangles(x0, x1, y0, y1):
    """Area of the unit disk inside each rectangle [x0, x1] x [y0, y1] (broadcasting)."""
    a = _area_left_of_and_below
    return a(x1, y1) - a(x0, y1) - a(x1, y0) + a(x0, y0)


def mirror_ball_texel_solid_angles(width, height):
    """(height, width) float64: exact solid angle of every texel; they sum to 4 pi."""
    xs = 2.0 * np.arange(width + 1, dtype=np.float64) / width - 1.0
    zs = 2.0 * np.arange(height + 1, dtype=np.float64) / height - 1.0
    area = disk_area_in_rectangles(xs[None, :-1], xs[None, 1:], zs[:-1, None], zs[1:, None])
    return 4.0 * np.clip(area, 0.0, None)

"""The paper's texel weight for Blender's equirect map, beside the exact one of
:func:`shprt_addon.core.env.equirect.equirect_texel_solid_angles`. No bpy use.

Not used by a bake: kept to measure how far the centre-Jacobian (midpoint) weight is from
the exact texel solid angle (tests/core/test_env_projection.py,
benchmarks/measure_solid_angle_sinc.py, docs/NOTES-projection.md).
"""

import math

import numpy as np


def equirect_texel_solid_angles_midpoint(width, height):
    """(height,) float64: the centre-Jacobian approximation (2pi/W)(pi/H) cos(elevation).

    This is Ko & Ko's ``2*PI/width * 2*PI/height * sinc(theta)`` rewritten for a
    lat-long map, whose Jacobian is cos(elevation). It is a midpoint rule: its
    relative error is 1 - sinc(pi / (2H)) in every row, about (pi/2H)^2 / 6.
    """
    centres = math.pi * ((np.arange(height, dtype=np.float64) + 0.5) / height - 0.5)
    return (2.0 * math.pi / width) * (math.pi / height) * np.cos(centres)

"""Slow, obvious reference for core/lights: each light's radiance seen from the centre, ray by
ray, integrated against the SH basis by a dense midpoint rule. No bpy use.

The radiance is written out here from Cycles' formulas (docs/NOTES-lights.md) without the
core's caps, zonal rotations or area quadrature: a ray from the centre either meets the
light's sphere, disk, sun disc or area shape or not, and carries the light's radiance times
the spot or spread factor. The midpoint rule over cos(theta) x phi about a chosen axis is
accurate to O(1/n) at the light's outline, which the tests' tolerance allows for.
"""

import math

import numpy as np

from ..core.sh.basis import sh_basis


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _smoothstep(f):
    f = np.clip(f, 0.0, 1.0)
    return f * f * (3.0 - 2.0 * f)


def radiance_seen(light, centre, dirs):
    """(n,) radiance per unit strength that rays from ``centre`` along ``dirs`` (n, 3) meet."""
    centre = np.asarray(centre, dtype=np.float64)
    m = light.matrix
    if light.type == "SUN":
        half = 0.5 * light.angle
        inside = dirs @ _unit(m[:3, 2]) >= math.cos(half)
        value = 1.0 / (math.pi * math.sin(half) ** 2) if light.normalize else 1.0
        return np.where(inside, value, 0.0)
    if light.type in ("POINT", "SPOT"):
        r = light.radius
        to_light = m[:3, 3] - centre
        d = np.linalg.norm(to_light)
        if light.soft_falloff:      # a disk of radius r facing the centre
            along = dirs @ (to_light / d)
            t = d / np.where(along > 0, along, 1.0)
            miss = np.linalg.norm(dirs * t[:, None] - to_light, axis=1)
            hit = (along > 0) & (miss <= r)
        else:                       # a sphere of radius r
            b = dirs @ to_light
            hit = (b > 0) & (b * b - (d * d - r * r) >= 0)
        value = 1.0 / (4.0 * math.pi * math.pi * r * r) if light.normalize else 1.0 / math.pi
        out = np.where(hit, value, 0.0)
        if light.type == "SPOT":
            cos_half = math.cos(0.5 * light.spot_size)
            # Each direction taken into the light's own frame (solving with its transform, as
            # Cycles applies the inverse transform) and normalised: an elliptical cone under a
            # non-uniform scale, the round one about +Z without.
            local = np.linalg.solve(m[:3, :3], dirs.T).T
            cos_axis = local[:, 2] / np.linalg.norm(local, axis=1)
            if light.spot_blend > 0:
                out = out * _smoothstep((cos_axis - cos_half) / ((1.0 - cos_half) * light.spot_blend))
            else:
                out = out * (cos_axis > cos_half)
        return out
    # AREA
    n = -_unit(m[:3, 2])
    u, v = _unit(m[:3, 0]), _unit(m[:3, 1])
    len_u = np.linalg.norm(m[:3, 0]) * light.size
    len_v = np.linalg.norm(m[:3, 1]) * (light.size_y if light.shape in ("RECTANGLE", "ELLIPSE") else light.size)
    round_ = light.shape in ("DISK", "ELLIPSE")
    area = len_u * len_v * (math.pi / 4 if round_ else 1.0)
    h = (centre - m[:3, 3]) @ n
    if h <= 0:
        return np.zeros(dirs.shape[0])
    facing = -(dirs @ n)                         # cos of the angle to the light's normal
    t = h / np.where(facing > 0, facing, 1.0)
    hit_point = centre + dirs * t[:, None] - m[:3, 3]
    a, b = (hit_point @ u) / (0.5 * len_u), (hit_point @ v) / (0.5 * len_v)
    inside = (a * a + b * b <= 1.0) if round_ else ((np.abs(a) <= 1) & (np.abs(b) <= 1))
    value = 1.0 / (math.pi * area) if light.normalize else 1.0 / math.pi
    out = np.where((facing > 0) & inside, value, 0.0)
    if light.spread < math.pi:
        half = 0.5 * light.spread
        tan_a = np.sqrt(np.clip(1 - facing ** 2, 0, None)) / np.where(facing > 0, facing, 1.0)
        out = out * np.maximum(math.tan(half) - tan_a, 0.0) / (math.tan(half) - half)
    return out


def light_projection_by_midpoints(light, centre, bands, axis, theta_max, n_z=1500, n_phi=1500):
    """(bands**2,) float64: the integral of radiance_seen x Y_k over the cap of ``theta_max``
    about ``axis`` (which must hold all of the light), by the midpoint rule in cos(theta), phi."""
    a = _unit(axis)
    helper = np.eye(3)[np.argmin(np.abs(a))]
    e1 = _unit(np.cross(helper, a))
    e2 = np.cross(a, e1)
    z_lo = math.cos(theta_max)
    dz = (1.0 - z_lo) / n_z
    z = z_lo + dz * (np.arange(n_z) + 0.5)
    phi = 2.0 * math.pi * (np.arange(n_phi) + 0.5) / n_phi
    total = np.zeros(bands * bands)
    s = np.sqrt(1.0 - z * z)
    for start in range(0, n_z, 100):
        zz, ss = z[start:start + 100, None], s[start:start + 100, None]
        dirs = (zz[..., None] * a + ss[..., None] * (np.cos(phi)[None, :, None] * e1
                                                      + np.sin(phi)[None, :, None] * e2)).reshape(-1, 3)
        values = radiance_seen(light, centre, dirs) * dz * (2.0 * math.pi / n_phi)
        total += sh_basis(dirs, bands).T @ values
    return total

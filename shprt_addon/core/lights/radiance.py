"""A scene light's radiance along given directions, as seen from a centre: for pictures. No bpy use.

project-env's ``--preview`` draws the world and the scene lights side by side with their SH
reconstruction; this gives each light's radiance per ray (Cycles' units, cycles_units.py): a
ray from the centre meets the sun's disc, the point or spot light's sphere (or its disk facing
the centre, soft falloff), or the area light's shape, and carries the light's radiance times
the spot or spread factor. Deltas (a sun of angle 0, a point of radius 0, an area of size 0)
have no radiance a ray can meet: :func:`drawable_size` says how large a light looks, so that a
caller can leave out those below its pixel. The test oracle it is held against is
reference/light_projection_reference.py's ``radiance_seen``.
"""

import math

import numpy as np

from .cycles_units import (area_of_emitter, area_radiance, point_radiance, spot_attenuation, spread_attenuation,
                           sun_cap_radiance)
from .sources import area_sides


def drawable_size(light, centre):
    """The light's angular diameter (radians) seen from ``centre`` (3,): 0 for a delta, and for a
    point or spot light at the centre itself (no direction to draw it in)."""
    d = float(np.linalg.norm(light.position - np.asarray(centre, dtype=np.float64)))
    if light.type == "SUN":
        return float(min(light.angle, math.pi))
    if light.type in ("POINT", "SPOT"):
        return 2.0 * math.atan2(light.radius, d) if d > 0.0 else 0.0
    len_u, len_v, _ = area_sides(light)
    if area_of_emitter(len_u, len_v, False) == 0.0:
        return 0.0
    return 2.0 * math.atan2(0.5 * math.hypot(len_u, len_v), d) if d > 0.0 else math.pi


def light_radiance(light, centre, dirs):
    """(n, 3) float64 radiance of ``light`` (a sources.LightSource) along unit ``dirs`` (n, 3) from
    ``centre`` (3,); zero for a delta (drawable_size 0)."""
    dirs = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    centre = np.asarray(centre, dtype=np.float64).reshape(3)
    if drawable_size(light, centre) == 0.0:
        return np.zeros((dirs.shape[0], 3))
    if light.type == "SUN":
        per_unit = _sun(light, dirs)
    elif light.type in ("POINT", "SPOT"):
        per_unit = _point_or_spot(light, centre, dirs)
    else:
        per_unit = _area(light, centre, dirs)
    return per_unit[:, None] * light.strength[None, :]


def _sun(light, dirs):
    half = 0.5 * min(light.angle, math.pi)
    inside = dirs @ light.axis(2) >= math.cos(half)
    return np.where(inside, sun_cap_radiance(half, light.normalize), 0.0)


def _point_or_spot(light, centre, dirs):
    offset = light.position - centre
    d = float(np.linalg.norm(offset))
    r = light.radius
    towards = offset / d
    cos_to = dirs @ towards
    if light.soft_falloff:
        # The disk of radius r facing the centre subtends atan(r / d): inside that cone.
        hit = cos_to >= d / math.hypot(d, r)
    elif d <= r:
        hit = np.ones(dirs.shape[0], dtype=bool)           # inside the sphere: every direction
    else:
        hit = cos_to >= math.sqrt(max(d * d - r * r, 0.0)) / d
    value = np.where(hit, point_radiance(r, light.normalize), 0.0)
    if light.type == "SPOT" and not (d <= r and not light.soft_falloff):
        value = value * spot_attenuation(light.spot_cosines(dirs), light.spot_size, light.spot_blend)
    return value


def _area(light, centre, dirs):
    len_u, len_v, ellipse = area_sides(light)
    normal = -light.axis(2)
    axis_u, axis_v = light.axis(0), light.axis(1)
    height = float((centre - light.position) @ normal)
    if not height > 0.0:
        return np.zeros(dirs.shape[0])                      # behind the light: its back emits nothing
    facing = -(dirs @ normal)
    ahead = facing > 0.0
    t = np.where(ahead, height / np.where(ahead, facing, 1.0), 0.0)
    on_plane = centre[None, :] + dirs * t[:, None] - light.position[None, :]
    a, b = (on_plane @ axis_u) / (0.5 * len_u), (on_plane @ axis_v) / (0.5 * len_v)
    inside = (a * a + b * b <= 1.0) if ellipse else ((np.abs(a) <= 1.0) & (np.abs(b) <= 1.0))
    value = np.where(ahead & inside, area_radiance(area_of_emitter(len_u, len_v, ellipse), light.normalize), 0.0)
    if light.spread < math.pi:
        value = value * spread_attenuation(np.clip(facing, 0.0, 1.0), light.spread)
    return value

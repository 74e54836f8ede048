"""The radiance of each Blender light type as Cycles renders it. No bpy use.

Read from Cycles' source (intern/cycles/scene/light.cpp ``copy_to_kernel``,
kernel/light/{sun,point,spot,area}.h, and blender/light.cpp for the strength) and held by
Cycles bakes in tests/blender/test_scene_lights_cycles.py; docs/NOTES-lights.md has the
derivations. ``strength`` below is Blender's ``color * energy * 2**exposure`` (times the
temperature colour when it is used), per colour channel:

- SUN, strength S (W/m^2), angle 2 alpha: uniform radiance S / (pi sin^2 alpha) over a cap of
  half-angle alpha, so a face-on plane receives E = S exactly (the cap's projected solid angle
  is pi sin^2 alpha). alpha = 0 is a delta: E = S from the direction. Not normalised
  (``normalize`` off): radiance S.
- POINT / SPOT, power P (W), radius r: radiance P / (pi * 4 pi r^2) (the power spread over a
  sphere of area 4 pi r^2, then W/m^2 -> W/(m^2 sr) by 1/pi), so the radiant intensity is
  P / (4 pi) W/sr. r = 0: a delta of intensity P / (4 pi). Seen from a point at distance d the
  light is a cap of half-angle asin(r/d) ("sphere" light, ``use_soft_falloff`` off) or the
  disk facing the point, a cap of half-angle atan(r/d) (soft falloff, Blender's default).
- SPOT adds, per direction of travel D (from the light to the lit point), Cycles'
  smoothstep((D.z_local - cos(size/2)) / ((1 - cos(size/2)) * blend)) with z_local the spot's
  axis (the light's -Z).
- AREA, power P, area A (ellipses pi/4 of the rectangle): radiance P / (pi A) leaving the front
  face (the light's -Z side) only, times the spread attenuation
  (tan(s/2) - tan(a)) / (tan(s/2) - s/2) at angle a from the normal (1 at spread = 180 deg).
"""

import math

import numpy as np

#: The light types read from Blender (``bpy.types.Light.type``); HEMI went in 2.8.
LIGHT_TYPES = ("SUN", "POINT", "SPOT", "AREA")
#: Area light shapes; DISK and ELLIPSE are the ellipses.
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")


def sun_cap_radiance(half_angle, normalize=True):
    """Radiance per unit strength of a sun disc of half-angle ``half_angle`` (radians > 0)."""
    return 1.0 / (math.pi * math.sin(half_angle) ** 2) if normalize else 1.0


def point_radiance(radius, normalize=True):
    """Radiance per unit power of a point or spot light's sphere (radius > 0): 1 / (4 pi^2 r^2)."""
    return 1.0 / (math.pi * 4.0 * math.pi * radius * radius) if normalize else 1.0 / math.pi


def point_delta_intensity(normalize=True):
    """Radiant intensity per unit power of a point light of radius 0: 1 / (4 pi) (W/sr).

    Cycles gives a radius-0 point light the "area" 4 (PointLight::area), so its eval_fac is
    1 / (4 pi) normalised and 1 / pi not."""
    return 1.0 / (4.0 * math.pi) if normalize else 1.0 / math.pi


def area_of_emitter(len_u, len_v, ellipse):
    """Area (m^2) of an area light of world-space side lengths len_u x len_v."""
    area = len_u * len_v
    return area * math.pi / 4.0 if ellipse else area


def area_radiance(area, normalize=True):
    """Radiance per unit power leaving an area light: 1 / (pi A), or 1 / pi not normalised or A = 0."""
    return 1.0 / (math.pi * area) if (normalize and area > 0.0) else 1.0 / math.pi


def spread_normalisation(spread):
    """1 / (tan(s/2) - s/2) of Cycles' area spread, exact at small angles (series), 0 at 180 deg.

    The integral of cos(x) (1 - tan x / tan a) sin x over 0..a is (tan a - a) / (2 tan a), so this
    factor keeps the light's power independent of its spread (Cycles light.cpp)."""
    half = 0.5 * spread
    if spread >= math.pi:
        return 0.0
    if half < 1e-2:   # tan h - h = h^3/3 + 2 h^5/15 + 17 h^7/315 + ...: no cancellation
        return 1.0 / (half ** 3 / 3.0 + 2.0 * half ** 5 / 15.0 + 17.0 * half ** 7 / 315.0)
    return 1.0 / (math.tan(half) - half)


def spread_attenuation(cos_angle, spread):
    """Cycles' area spread factor at angle a from the light's normal.

    cos_angle : (n,) float, cos(a) (> 0: in front). Returns (n,) float64; 1 everywhere at
    spread = 180 deg; ``spread`` > 0 (spread 0 is the collimated beam, handled apart)."""
    c = np.clip(np.asarray(cos_angle, dtype=np.float64), 1e-300, 1.0)
    if spread >= math.pi:
        return np.ones_like(c)
    tan_a = np.sqrt(np.clip(1.0 - c * c, 0.0, None)) / c
    return np.maximum(math.tan(0.5 * spread) - tan_a, 0.0) * spread_normalisation(spread)


def spot_attenuation(cos_to_axis, spot_size, spot_blend):
    """Cycles' spot factor smoothstep((cos - cos(size/2)) / ((1 - cos(size/2)) blend)).

    cos_to_axis : (n,) float, cosine between the direction of travel and the spot's axis.
    Returns (n,) float64 in [0, 1]. Blend 0 is a hard edge; size 0 lights nothing."""
    c = np.asarray(cos_to_axis, dtype=np.float64)
    cos_half = math.cos(0.5 * spot_size)
    width = (1.0 - cos_half) * spot_blend
    if width <= 0.0:
        return (c > cos_half).astype(np.float64) if spot_size > 0 else np.zeros_like(c)
    f = np.clip((c - cos_half) / width, 0.0, 1.0)
    return f * f * (3.0 - 2.0 * f)


def spot_edges(spot_size, spot_blend):
    """Cosines where the spot factor has a corner (its 0 and its 1): where quadrature splits."""
    cos_half = math.cos(0.5 * spot_size)
    return [cos_half, min(1.0, cos_half + (1.0 - cos_half) * spot_blend)]

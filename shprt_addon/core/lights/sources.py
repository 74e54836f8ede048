"""A scene light as arrays, its SH projection seen from a centre, and how far from distant it is.

No bpy use. The Blender side (blender/scene/light_sources.py) fills :class:`LightSource` from a
light object; :func:`project_light_source` turns it into (bands**2, 3) coefficients in the
convention of the world's: L_k = integral of L(w) Y_k(w) dw per colour channel, radiance
(not pre-convolved), Blender's frame. Point, spot and area lights are local: PRT's light is
distant, so they are projected as seen from one centre (the baked group's bounds by
default) and :func:`angle_from_distant` measures how wrong that is over the baked points.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from ..bands import check_bands
from ..sh.basis import sh_basis
from .area_quadrature import area_light_projection, foot_inside
from .caps import cap_zonal, weighted_cap_projection, zonal_towards
from .cycles_units import (AREA_SHAPES, LIGHT_TYPES, area_of_emitter, area_radiance, point_delta_intensity,
                           point_radiance, spot_attenuation, spot_edges, spread_attenuation, sun_cap_radiance)

#: Where point, spot and area lights are seen from (``--light-centre``, scene.shprt.light_centre):
#: the centre of the baked group's bounds (one light for all), or each object's own centre.
LIGHT_CENTRES = ("group", "object")
#: Largest angle (degrees) between a local light's direction seen from the centre and seen
#: from a baked point before the report warns. The clamped cosine changes by up to sin(angle)
#: of its peak when the light's direction is off by that angle: 10 degrees is 17%, about the
#: largest error that 9 coefficients already make for a small light (its clamped cosine's
#: truncation), so above it the centre's approximation is the larger error.
DISTANT_WARNING_DEGREES = 10.0
#: A light of no size closer to the centre than this fraction of the group's size is "at the
#: centre": its direction is then rounding noise (a float32 bounding box is off by ~1e-7 of
#: its size) and its 1/d^2 would be enormous, so it is refused rather than guessed.
AT_CENTRE_FRACTION = 1e-6
#: A light seen under less than this angle (radians) is taken as its limit, a delta: the
#: relative error is of the order of the angle squared (1e-12), while the cap's radiance
#: 1 / r^2 or 1 / sin^2 would overflow for the tiniest lights (radius 1e-200).
DELTA_ANGLE = 1e-6
#: A light transform whose linear part, scaled to a largest entry of 1, has a determinant at or
#: below this cannot be inverted to the spot's frame: some axis is scaled to (nearly) zero.
SINGULAR_TRANSFORM = 1e-12


@dataclass
class LightSource:
    """One Blender light, as arrays (units of Cycles: docs/NOTES-lights.md).

    strength : (3,) float, Blender's colour x energy x 2**exposure per channel: W/m^2 for a
        sun, W for the others.
    matrix : (4, 4) float, the light object's world matrix (it shines along its -Z).
    """
    name: str
    type: str
    strength: np.ndarray
    matrix: np.ndarray
    radius: float = 0.0             # POINT, SPOT: shadow_soft_size (m)
    soft_falloff: bool = True       # POINT, SPOT: use_soft_falloff (the radius is a disk facing the point)
    angle: float = 0.0              # SUN: angular diameter (radians)
    spot_size: float = math.pi / 4  # SPOT: full cone angle (radians)
    spot_blend: float = 0.15        # SPOT
    shape: str = "SQUARE"           # AREA: AREA_SHAPES
    size: float = 1.0               # AREA (m)
    size_y: float = 1.0             # AREA, RECTANGLE and ELLIPSE (m)
    spread: float = math.pi         # AREA (radians)
    normalize: bool = True          # Light.normalize: strength is the power, not the radiance
    notes: list = field(default_factory=list)

    def __post_init__(self):
        if self.type not in LIGHT_TYPES:
            raise ValueError(f"light '{self.name}': type {self.type!r} is not one of {', '.join(LIGHT_TYPES)}")
        if self.type == "AREA" and self.shape not in AREA_SHAPES:
            raise ValueError(f"light '{self.name}': area shape {self.shape!r} is not one of {', '.join(AREA_SHAPES)}")
        self.strength = np.asarray(self.strength, dtype=np.float64).reshape(3)
        self.matrix = np.asarray(self.matrix, dtype=np.float64).reshape(4, 4)
        if not (np.all(np.isfinite(self.strength)) and np.all(np.isfinite(self.matrix))):
            raise ValueError(f"light '{self.name}': strength or transform is not finite")
        for setting in ("radius", "angle", "spot_size", "spot_blend", "size", "size_y", "spread"):
            value = getattr(self, setting)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"light '{self.name}': {setting} must be finite and >= 0, got {value}")

    @property
    def position(self):
        """(3,) float64 world position."""
        return self.matrix[:3, 3].copy()

    def axis(self, column):
        """(3,) float64 unit world direction of the object's local axis ``column`` (0 x, 1 y, 2 z)."""
        v = self.matrix[:3, column]
        n = np.linalg.norm(v)
        if not n > 0.0:
            raise ValueError(f"light '{self.name}': its transform has a zero scale")
        return v / n

    def spot_frame(self):
        """(3, 3) float64: the inverse of the transform's linear part, world -> the light's own frame.

        A spot's cone is round in its own frame, so under a non-uniform scale (or a shear from
        its parents) it is elliptical in the world, as Cycles makes it (kernel/light/spot.h:
        spot_light_to_local transforms a direction by the light's inverse transform and
        normalises it). ValueError, naming the light, where the transform cannot be inverted."""
        linear = self.matrix[:3, :3]
        scale = max(float(np.abs(linear).max()), np.finfo(float).tiny)
        if not abs(np.linalg.det(linear / scale)) > SINGULAR_TRANSFORM:
            raise ValueError(f"light '{self.name}': its transform has a zero scale")
        return np.linalg.inv(linear)

    def spot_cosines(self, dirs):
        """(n,) float64: for unit directions ``dirs`` (n, 3) from the lit point towards the light,
        the cosine to the spot's axis in its own frame (``spot_frame``): the z of the normalised
        direction there (the spot shines along its -Z, so a point straight below it has 1).
        Without scale or shear this is dirs . axis(2)."""
        local = np.asarray(dirs, dtype=np.float64) @ self.spot_frame().T
        length = np.linalg.norm(local, axis=1)
        return np.divide(local[:, 2], length, out=np.zeros_like(length), where=length > 0)


def project_light_source(light, centre, bands, group_size=0.0):
    """(bands**2, 3) float64 SH light of ``light`` seen from ``centre`` (3,).

    group_size : the size (m) of what the light shines on (the baked group's bounds
    diagonal); a light of no size within AT_CENTRE_FRACTION of it from the centre is refused."""
    bands = check_bands(bands)
    near = AT_CENTRE_FRACTION * float(group_size)
    return np.outer(_unit_projection(light, np.asarray(centre, dtype=np.float64).reshape(3), bands, near),
                    light.strength)


def _unit_projection(light, centre, bands, near):
    """(bands**2,) float64: the projection per unit strength (one colour channel)."""
    if light.type == "SUN":
        return _sun(light, bands)
    if light.type in ("POINT", "SPOT"):
        return _point_or_spot(light, centre, bands, near)
    return _area(light, centre, bands, near)


def _sun(light, bands):
    towards = light.axis(2)            # the sun shines along its -Z: it is seen along +Z
    half = 0.5 * min(light.angle, math.pi)
    if half < DELTA_ANGLE:
        return sh_basis(towards[None, :], bands)[0]          # a delta: S Y_k(d) exactly
    return sun_cap_radiance(half, light.normalize) * zonal_towards(cap_zonal(half, bands), towards)


def _point_or_spot(light, centre, bands, near=0.0):
    offset = light.position - centre
    d = float(np.linalg.norm(offset))
    r = light.radius

    def spot(dirs):
        if light.type != "SPOT":
            return np.ones(dirs.shape[0])
        return spot_attenuation(light.spot_cosines(dirs), light.spot_size, light.spot_blend)

    if r == 0.0 and d <= near:
        raise ValueError(f"light '{light.name}': a point light of radius 0 at the centre itself has no "
                         f"direction; move it off the centre or give it a radius")
    if r == 0.0 or r < DELTA_ANGLE * d:
        # Radius 0, or so small from here that the cap is its limit: I / d^2 from the light's
        # direction, I = P / (4 pi) (the cap's radiance times its projected solid angle pi r^2/d^2).
        w = offset / d
        intensity = point_delta_intensity(light.normalize) if (r == 0.0 or light.normalize) \
            else r * r              # normalize off: radiance P / pi over pi r^2
        return intensity / (d * d) * spot(w[None, :])[0] * sh_basis(w[None, :], bands)[0]
    radiance = point_radiance(r, light.normalize)
    inside = d == 0.0 or (d <= r and not light.soft_falloff)
    if inside:
        # The centre is inside the light's sphere: Cycles lights every direction with its
        # radiance and applies no spot cone there; so does this (a uniform sphere).
        return radiance * zonal_towards(cap_zonal(math.pi, bands), np.array([0.0, 0.0, 1.0]))
    half = math.atan2(r, d) if light.soft_falloff else math.asin(r / d)
    if light.type == "POINT":
        return radiance * zonal_towards(cap_zonal(half, bands), offset)
    return radiance * weighted_cap_projection(offset, half, spot, bands, light.spot_frame(),
                                              spot_edges(light.spot_size, light.spot_blend))


def area_sides(light):
    """(len_u, len_v, ellipse): the area light's world side lengths (m) and whether it is round."""
    scale_u = float(np.linalg.norm(light.matrix[:3, 0]))
    scale_v = float(np.linalg.norm(light.matrix[:3, 1]))
    own_y = light.shape in ("RECTANGLE", "ELLIPSE")
    return (scale_u * light.size, scale_v * (light.size_y if own_y else light.size),
            light.shape in ("DISK", "ELLIPSE"))


def _area(light, centre, bands, near=0.0):
    len_u, len_v, ellipse = area_sides(light)
    normal = -light.axis(2)            # an area light emits from its -Z face
    axis_u, axis_v = light.axis(0), light.axis(1)
    origin = light.position
    area = area_of_emitter(len_u, len_v, ellipse)
    offset = origin - centre
    d = float(np.linalg.norm(offset))
    if area == 0.0 or max(len_u, len_v) < DELTA_ANGLE * d:
        # Cycles takes a light of no area as a point whose intensity is P cos(a) / pi; one too
        # small to resolve from here is that limit too (its radiance P / (pi A) times A).
        if d <= near:
            raise ValueError(f"light '{light.name}': an area light of size 0 at the centre itself has no direction")
        scale = 1.0 if (area == 0.0 or light.normalize) else area
        cos_a = float(-(offset / d) @ normal)
        if cos_a <= 0.0:
            return np.zeros(bands * bands)
        att = (math.pi * (math.tan(math.acos(min(cos_a, 1.0))) <= 1e-5) if light.spread == 0.0
               else float(spread_attenuation([cos_a], light.spread)[0]))
        return scale * cos_a * att / (math.pi * d * d) * sh_basis((offset / d)[None, :], bands)[0]
    if light.spread == 0.0:
        # A collimated beam: P / A on a face-on plane (normalised) from straight behind the
        # normal, where the centre's foot is on the light; nothing elsewhere.
        if not foot_inside(centre, origin, axis_u, axis_v, normal, len_u, len_v, ellipse):
            return np.zeros(bands * bands)
        return math.pi * area_radiance(area, light.normalize) * sh_basis(-normal[None, :], bands)[0]
    return area_radiance(area, light.normalize) * area_light_projection(
        centre, origin, axis_u, axis_v, normal, len_u, len_v, ellipse, min(light.spread, math.pi), bands)


def angle_from_distant(light, centre, points):
    """Largest angle (degrees) between the light's direction from ``centre`` and from each point.

    points : (n, 3) float, the baked points. A sun is distant: 0. A local light is taken at
    its position; points at the light's position itself count as 180 degrees."""
    if light.type == "SUN":
        return 0.0
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if p.shape[0] == 0:
        return 0.0
    from_centre = light.position - np.asarray(centre, dtype=np.float64)
    norm_c = np.linalg.norm(from_centre)
    if norm_c == 0.0:
        return 180.0
    from_points = light.position[None, :] - p
    norms = np.linalg.norm(from_points, axis=1)
    cosines = np.where(norms > 0.0, (from_points @ (from_centre / norm_c)) / np.where(norms > 0, norms, 1.0), -1.0)
    return float(np.degrees(np.arccos(np.clip(cosines.min(), -1.0, 1.0))))

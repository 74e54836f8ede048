"""Helpers for the scene-light tests: light objects of every type, and their LightSources."""

import math

import bpy
import numpy as np


def add_light(scene, kind, name=None, location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0),
              **settings):
    """A LIGHT object of ``kind`` linked to ``scene``, its data set from ``settings``, the object
    placed at ``location``, turned by ``rotation`` (XYZ Euler) and scaled by ``scale``."""
    data = bpy.data.lights.new(name or kind.title(), kind)
    for key, value in settings.items():
        setattr(data, key, value)
    obj = bpy.data.objects.new(name or kind.title(), data)
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    return obj


#: One light of each type and shape, placed above a small object at the origin, for the
#: Cycles comparisons: (kind, location, rotation, settings).
LIGHT_CASES = {
    "sun delta": ("SUN", (0, 0, 0), (0.4, 0.3, 0), dict(energy=3.0, angle=0.0)),
    "sun 60": ("SUN", (0, 0, 0), (0.4, 0.3, 0), dict(energy=3.0, angle=math.radians(60))),
    "sun 180": ("SUN", (0, 0, 0), (0.4, 0.3, 0), dict(energy=3.0, angle=math.radians(180))),
    "point radius 0": ("POINT", (0.5, 1, 3), (0, 0, 0), dict(energy=100.0, shadow_soft_size=0.0)),
    "point soft": ("POINT", (0.5, 1, 3), (0, 0, 0), dict(energy=100.0, shadow_soft_size=0.5)),
    "point sphere": ("POINT", (0.5, 1, 3), (0, 0, 0), dict(energy=100.0, shadow_soft_size=0.5,
                                                            use_soft_falloff=False)),
    "point large near": ("POINT", (0.5, 1, 1), (0, 0, 0), dict(energy=100.0, shadow_soft_size=1.5)),
    "spot": ("SPOT", (0, 1, 3), (math.radians(-12), 0, 0), dict(energy=100.0, shadow_soft_size=0.3,
                                                                spot_size=math.radians(50), spot_blend=0.5)),
    # A non-uniform object scale makes the cone elliptical: the ball is 30 degrees off the axis,
    # outside the round 50-degree cone, but at 14 degrees in the spot's own (scaled) frame, in
    # its full light, where the factor is flat over the ball (in the blend its gradient across
    # even a 5 mm ball would show in the fitted band 1).
    "spot scaled": ("SPOT", (0, 1, 3), (math.radians(11.6), 0, 0),
                    dict(energy=100.0, shadow_soft_size=0.1, spot_size=math.radians(50), spot_blend=0.5,
                         scale=(1.3, 2.5, 1.1))),
    "area rectangle": ("AREA", (0.3, 0.2, 1.5), (0.3, 0.2, 0), dict(energy=100.0, shape='RECTANGLE',
                                                                    size=2.0, size_y=1.0)),
    "area disk spread 50": ("AREA", (0.3, 0.2, 1.5), (0.3, 0.2, 0), dict(energy=100.0, shape='DISK', size=2.0,
                                                                         spread=math.radians(50))),
    "area ellipse spread 120": ("AREA", (0.3, 0.2, 1.5), (0.3, 0.2, 0),
                                dict(energy=100.0, shape='ELLIPSE', size=2.0, size_y=0.5,
                                     spread=math.radians(120))),
    # Light.normalize off: the strength is the radiance's scale, not the power (Cycles drops the areas)
    "sun 10 not normalised": ("SUN", (0, 0, 0), (0.4, 0.3, 0), dict(energy=3.0, angle=math.radians(10),
                                                                     normalize=False)),
    "point not normalised": ("POINT", (0.5, 1, 3), (0, 0, 0), dict(energy=100.0, shadow_soft_size=0.5,
                                                                    normalize=False)),
    "area not normalised": ("AREA", (0.3, 0.2, 1.5), (0.3, 0.2, 0), dict(energy=10.0, shape='SQUARE', size=0.5,
                                                                         normalize=False)),
    "spot, exposure and temperature": ("SPOT", (0, 1, 3), (math.radians(-12), 0, 0),
                                       dict(energy=50.0, exposure=1.5, use_temperature=True, temperature=4000.0,
                                            shadow_soft_size=0.3, spot_size=math.radians(40), spot_blend=0.0)),
}


def matrix_of(obj):
    return np.array(obj.matrix_world, dtype=np.float64)

"""Live scene lights: a stored light source that moves, turns or changes is projected again,
alone, from the centre it was first projected from (and from each own-light mesh's centre,
--light-centre object); the total is re-summed (no bake).

The angle from distant is then measured over the corners of the group's bounds (the vertices
are not kept), which is close to, and never far below, the figure over the vertices.
"""

import bpy
import numpy as np

from ...core.lights.sources import angle_from_distant, project_light_source
from ..scene.light_sources import bounds_corners, light_source
from ..scene.light_store import replace_source_coefficients, stored_light


def changed_light_names(depsgraph, scene):
    """Names of the scene's LIGHT objects whose transform or light data the depsgraph updated."""
    names, data = set(), set()
    for update in depsgraph.updates:
        target = update.id
        if isinstance(target, bpy.types.Object) and target.type == 'LIGHT' and update.is_updated_transform:
            names.add(target.original.name)
        elif isinstance(target, bpy.types.Light):
            data.add(target.original.name)
    if data:
        names.update(o.name for o in scene.objects if o.type == 'LIGHT' and o.data.name in data)
    return names


def refresh_light_sources(scene, names):
    """Re-project the stored sources among ``names`` and update the stored total and the preview.

    Returns the names re-projected. A light whose new projection fails keeps its last one."""
    sources = scene.shprt.light_sources
    done = []
    for name in sorted(names):
        item, obj = sources.get(name), scene.objects.get(name)
        if item is None or obj is None or obj.type != 'LIGHT' or not item.bands:
            continue
        centre = np.array(item.centre, dtype=np.float64)
        corners = bounds_corners(item.bounds_min, item.bounds_max)
        size = float(np.linalg.norm(np.subtract(item.bounds_max, item.bounds_min)))
        try:
            light = light_source(obj)
            coefficients = project_light_source(light, centre, item.bands, size)
        except ValueError:
            continue
        replace_source_coefficients(scene, name, coefficients, angle_from_distant(light, centre, corners))
        _refresh_object_lights(scene, light, item.bands)
        done.append(name)
    if done:
        from .material import update_preview_light
        light = stored_light(scene)
        if light is not None:
            update_preview_light(light)
    return done


def _refresh_object_lights(scene, light, bands):
    """The moved light's projection on every mesh with its own light, from that mesh's own centre."""
    from ..scene.object_lights import (meshes_with_own_light, object_light_centre, object_light_sources,
                                       replace_object_source)
    for mesh in meshes_with_own_light(scene):
        if light.name not in {s["name"] for s in object_light_sources(mesh)}:
            continue
        centre, (low, high) = object_light_centre(mesh)
        try:
            coefficients = project_light_source(light, centre, bands, float(np.linalg.norm(high - low)))
        except ValueError:
            continue
        replace_object_source(scene, mesh, light.name, coefficients,
                              angle_from_distant(light, centre, bounds_corners(low, high)))

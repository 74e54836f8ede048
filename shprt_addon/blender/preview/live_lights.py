"""Live scene lights: a stored light source that moves, turns or changes is projected again,
alone, from the centre it was first projected from (and from each own-light mesh's centre,
--light-centre object); the total is re-summed (no bake). A light instanced by a collection or
geometry nodes (stored as "Instancer/Light") is projected again when its instancer moves or its
geometry (nodes) changes, or when the light itself moves or changes.

The angle from distant is then measured over the corners of the group's bounds (the vertices
are not kept), which is close to, and never far below, the figure over the vertices.
"""

import bpy
import numpy as np

from ...core.lights.sources import angle_from_distant, project_light_source
from ..scene.light_sources import INSTANCE_SEPARATOR, bounds_corners, instanced_lights, light_source
from ..scene.light_store import replace_source_coefficients, stored_light


def changed_light_names(depsgraph, scene):
    """Names of the stored light sources the depsgraph's updates moved or changed: the scene's LIGHT
    objects whose transform or light data changed, and the instanced lights ("Instancer/Light")
    whose instancer's transform or geometry changed, or whose light moved or changed."""
    names, data, moved = set(), set(), set()
    for update in depsgraph.updates:
        target = update.id
        if isinstance(target, bpy.types.Object):
            if target.type == 'LIGHT' and update.is_updated_transform:
                names.add(target.original.name)
            if update.is_updated_transform or update.is_updated_geometry:
                moved.add(target.original.name)
        elif isinstance(target, bpy.types.Light):
            data.add(target.original.name)
    changed_lights = {o.name for o in bpy.data.objects if o.type == 'LIGHT' and o.data is not None
                      and o.data.name in data} if data else set()
    names.update(n for n in changed_lights if n in scene.objects)
    for item in scene.shprt.light_sources:
        instancer, separator, light = item.name.partition(INSTANCE_SEPARATOR)
        # "Lamp 2" is the second instance of "Lamp" by the same instancer (instanced_lights)
        if separator and (instancer in moved or _instanced_light(light) & (moved | changed_lights)):
            names.add(item.name)
    return names


def _instanced_light(part):
    """{light object names} an instanced source's light part can be: itself, and without a " N" count."""
    base, _, count = part.rpartition(" ")
    return {part, base} if base and count.isdigit() else {part}


def refresh_light_sources(scene, names, depsgraph=None):
    """Re-project the stored sources among ``names`` and update the stored total and the preview.

    An instanced source ("Instancer/Light") is taken where ``depsgraph`` (default: the context's)
    instances it now; one no longer instanced keeps its last projection, as does a light whose
    new projection fails. Returns the names re-projected."""
    sources = scene.shprt.light_sources
    instances = None
    done = []
    for name in sorted(names):
        item = sources.get(name)
        if item is None or not item.bands:
            continue
        if INSTANCE_SEPARATOR in name and name not in scene.objects:
            instances = instanced_lights(depsgraph) if instances is None else instances
            if name not in instances:
                continue
            obj, matrix, _ = instances[name]
        else:
            obj, matrix = scene.objects.get(name), None
            if obj is None or obj.type != 'LIGHT':
                continue
        centre = np.array(item.centre, dtype=np.float64)
        corners = bounds_corners(item.bounds_min, item.bounds_max)
        size = float(np.linalg.norm(np.subtract(item.bounds_max, item.bounds_min)))
        try:
            light = light_source(obj) if matrix is None else light_source(obj, matrix, name)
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

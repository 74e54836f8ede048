"""Storing the light coefficients on the scene, so that they survive save and reload.

The stored light (``light_coefficients``, what the preview, the glTF export and the bake
report use) is the total: the world's part plus every enabled scene light source times its
factor. The parts are kept apart (``light_world_coefficients`` and the ``light_sources``
collection, docs/INTERFACE.md), so turning a source on or off or changing its factor
re-sums them (:func:`resum_light`), never re-projects or re-bakes.
"""

import numpy as np

from ...core.bands import MAX_BANDS, bands_from_n_coeffs

#: Rows of the stored light: room for the largest band count.
LIGHT_ROWS = MAX_BANDS * MAX_BANDS


def _padded(coefficients, scene_name, what):
    c = np.asarray(coefficients, dtype=np.float64)
    bands = bands_from_n_coeffs(c.shape[0])
    if not np.all(np.isfinite(c)):
        raise ValueError(f"scene '{scene_name}': refusing to store non-finite {what} coefficients")
    padded = np.zeros((LIGHT_ROWS, 3))
    padded[:c.shape[0]] = c
    return bands, [tuple(row) for row in padded]


def _rows(vector_property, bands):
    return np.array([tuple(row) for row in vector_property], dtype=np.float64)[:bands * bands]


def store_light(scene, coefficients, origin="", min_irradiance=0.0):
    """Write the world's (bands**2, 3) coefficients into ``scene.shprt`` and re-sum the total."""
    bands, rows = _padded(coefficients, scene.name, "light")
    settings = scene.shprt
    settings.light_world_coefficients = rows
    settings.light_world_bands = bands
    settings.light_origin = origin
    settings.light_min_irradiance = float(min_irradiance)
    resum_light(scene, min_irradiance)


def store_light_sources(scene, projected):
    """Replace the stored scene light sources by ``projected`` (light_sources.project_lights'
    list) and re-sum; a source that was stored before under the same name keeps its toggle
    and factor."""
    settings = scene.shprt
    kept = {s.name: (s.enabled, s.factor) for s in settings.light_sources}
    settings.light_sources.clear()
    for p in projected:
        bands, rows = _padded(p["coefficients"], scene.name, f"light '{p['name']}'")
        item = settings.light_sources.add()
        item.name = p["name"]
        item.light_type = p["type"]
        item.bands = bands
        item.coefficients = rows
        item.angle_from_distant = float(p.get("angle_from_distant", 0.0))
        if "centre" in p:                  # for re-projecting this light alone when it moves
            item.centre = tuple(float(v) for v in p["centre"])
            item.bounds_min, item.bounds_max = (tuple(float(v) for v in b) for b in p["bounds"])
        item["enabled"], item["factor"] = kept.get(p["name"], (True, 1.0))   # no update: one re-sum below
    resum_light(scene)


def replace_source_coefficients(scene, name, coefficients, angle_from_distant):
    """Write one stored source's new (bands**2, 3) coefficients (a light that moved) and re-sum."""
    item = scene.shprt.light_sources[name]
    item.bands, item.coefficients = _padded(coefficients, scene.name, f"light '{name}'")
    item.angle_from_distant = float(angle_from_distant)
    resum_light(scene)


def resum_light(scene, min_irradiance=None):
    """Total = world + sum of enabled sources x factor, written as the stored light.

    The total has the largest band count of its parts (missing bands count as 0). The
    stored minimum irradiance is recomputed when sources take part."""
    settings = scene.shprt
    parts = []
    if settings.light_world_bands:
        parts.append((settings.light_world_bands, _rows(settings.light_world_coefficients,
                                                        settings.light_world_bands), 1.0))
    for source in settings.light_sources:
        if source.enabled and source.bands:
            parts.append((source.bands, _rows(source.coefficients, source.bands), source.factor))
    if not parts:
        settings.light_bands = 0
        _rewrite_object_offsets(scene)
        return
    bands = max(b for b, _, _ in parts)
    total = np.zeros((bands * bands, 3))
    for b, rows, factor in parts:
        total[:b * b] += factor * rows
    settings.light_coefficients = _padded(total, scene.name, "light")[1]
    settings.light_bands = bands
    if len(parts) > 1 or not settings.light_world_bands:
        from ...core.sh.convolution import irradiance_range
        settings.light_min_irradiance = irradiance_range(total)["min_luminance"]
    elif min_irradiance is not None:
        settings.light_min_irradiance = float(min_irradiance)
    _rewrite_object_offsets(scene)


def _rewrite_object_offsets(scene):
    """Objects with their own light (--light-centre object) follow the scene's toggles and factors."""
    from .object_lights import rewrite_offsets
    rewrite_offsets(scene)


def stored_light(scene):
    """(bands**2, 3) float64 total coefficients stored on the scene, or None when there are none."""
    settings = scene.shprt
    if settings.light_bands == 0:
        return None
    return _rows(settings.light_coefficients, settings.light_bands)


def stored_world_light(scene):
    """(bands**2, 3) float64 world part of the stored light, or None."""
    settings = scene.shprt
    if settings.light_world_bands == 0:
        return None
    return _rows(settings.light_world_coefficients, settings.light_world_bands)


def stored_light_sources(scene):
    """[{name, type, coefficients (bands**2, 3), enabled, factor}] of the stored scene light sources."""
    return [{"name": s.name, "type": s.light_type, "coefficients": _rows(s.coefficients, s.bands),
             "enabled": bool(s.enabled), "factor": float(s.factor)} for s in scene.shprt.light_sources]


def light_rows(light, count):
    """(count, 3) float64: the first ``count`` rows of a (k, 3) light, rows it lacks (bands it was
    not projected to) as 0, so that it meets a transfer of ``count`` coefficients."""
    light = np.asarray(light, dtype=np.float64)
    rows = np.zeros((count, 3))
    used = min(count, light.shape[0])
    rows[:used] = light[:used]
    return rows

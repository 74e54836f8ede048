"""Storing the light coefficients on the scene, so that they survive save and reload."""

import numpy as np

from ...core.bands import MAX_BANDS, bands_from_n_coeffs

#: Rows of the stored light: room for the largest band count.
LIGHT_ROWS = MAX_BANDS * MAX_BANDS


def store_light(scene, coefficients, origin="", min_irradiance=0.0):
    """Write (bands**2, 3) coefficients into ``scene.shprt``."""
    c = np.asarray(coefficients, dtype=np.float64)
    bands = bands_from_n_coeffs(c.shape[0])
    if not np.all(np.isfinite(c)):
        raise ValueError(f"scene '{scene.name}': refusing to store non-finite light coefficients")
    padded = np.zeros((LIGHT_ROWS, 3))
    padded[:c.shape[0]] = c
    settings = scene.shprt
    settings.light_coefficients = [tuple(row) for row in padded]
    settings.light_bands = bands
    settings.light_origin = origin
    settings.light_min_irradiance = float(min_irradiance)


def stored_light(scene):
    """(bands**2, 3) float64 coefficients stored on the scene, or None when there are none."""
    settings = scene.shprt
    if settings.light_bands == 0:
        return None
    rows = np.array([tuple(row) for row in settings.light_coefficients], dtype=np.float64)
    return rows[:settings.light_bands ** 2]


def light_rows(light, count):
    """(count, 3) float64: the first ``count`` rows of a (k, 3) light, rows it lacks (bands it was
    not projected to) as 0, so that it meets a transfer of ``count`` coefficients."""
    light = np.asarray(light, dtype=np.float64)
    rows = np.zeros((count, 3))
    used = min(count, light.shape[0])
    rows[:used] = light[:used]
    return rows

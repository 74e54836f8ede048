"""One entry point for "project the light this scene's settings name" (UI and CLI)."""

from ...core.sh.convolution import (AUTO_WINDOW, AUTO_WINDOW_SHAPE, WINDOWS, apply_window, irradiance_range,
                                    unoccluded_nonnegative_width)
from .world_reader import project_hdri_file, project_world

#: The panel's enum identifiers (upper case) to the core's window names.
WINDOW_NAMES = {name.upper(): name for name in WINDOWS}


def project_scene_light(scene, bands=None, source=None, hdri_path=None, window=None):
    """Project the light named by ``scene.shprt`` (or the arguments that override it).

    Returns (light, windowed_coefficients, report) where ``light`` is the WorldLight,
    ``windowed_coefficients`` (bands**2, 3) is what gets stored and shaded with, and
    ``report`` a dict with the irradiance range before and after the window.
    """
    settings = scene.shprt
    bands = settings.bands if bands is None else bands
    source = settings.light_source if source is None else source
    hdri_path = settings.hdri_path if hdri_path is None else hdri_path
    window = WINDOW_NAMES[settings.window] if window is None else window.lower()   # the enum or a core name
    if source == 'HDRI':
        light = project_hdri_file(hdri_path, bands)
    else:
        light = project_world(scene, bands, settings.world_render_width)
    # 'auto' (the command line's): the widest Hanning window whose irradiance over the sphere
    # is non-negative; no window when the light needs none.
    shape, width = window, None
    if window == AUTO_WINDOW:
        width = unoccluded_nonnegative_width(light.coefficients)
        shape = "none" if width is None else AUTO_WINDOW_SHAPE
    windowed = apply_window(light.coefficients, shape, width)
    report = {
        "window": window,
        "window_width": width,
        "irradiance_range": irradiance_range(light.coefficients),
        "windowed_irradiance_range": irradiance_range(light.coefficients, shape, width),
    }
    return light, windowed, report

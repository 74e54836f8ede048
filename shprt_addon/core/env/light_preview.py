"""The picture that puts an environment beside its SH reconstruction. No bpy use.

Three equirect panels side by side, all in world directions (Blender's frame), at
one exposure so that they compare: the environment's radiance, the radiance of its
bands**2-coefficient reconstruction, and the irradiance E / pi that a white diffuse
surface facing each direction would show (which is what PRT shades with).
"""

import numpy as np

from ..bands import bands_from_n_coeffs
from .equirect import equirect_directions
from ..sh.basis import sh_basis
from ..colour import linear_to_srgb_bytes, luminance
from ..sh.convolution import irradiance

#: Mean luminance that the exposure maps the environment to (a mid-grey card).
MID_GREY = 0.18


def light_preview_panels(environment_radiance, light, width=512):
    """(height, 3 * width, 3) float64 linear panels, row 0 at the TOP (for a PNG).

    environment_radiance : callable taking (n, 3) world directions to (n, 3) radiance,
        or None when only the coefficients are known.
    light : (bands**2, 3) light coefficients.
    """
    height = width // 2
    dirs = equirect_directions(width, height).reshape(-1, 3)
    light = np.asarray(light, dtype=np.float64)
    bands = bands_from_n_coeffs(light.shape[0])
    radiance = sh_basis(dirs, bands) @ light
    env = environment_radiance(dirs)[:, :3] if environment_radiance is not None else radiance
    shading = irradiance(light, dirs) / np.pi
    panels = [np.asarray(p, dtype=np.float64).reshape(height, width, 3) for p in (env, radiance, shading)]
    mean = float(np.mean(luminance(panels[0])))
    exposure = MID_GREY / mean if mean > 0 else 1.0
    joined = np.concatenate(panels, axis=1) * exposure
    return joined[::-1]          # equirect rows are bottom-up; a PNG is top-down


def light_preview_png_pixels(environment_radiance, light, width=512):
    """(height, 3 * width, 3) uint8 sRGB of :func:`light_preview_panels`, negatives shown black."""
    return linear_to_srgb_bytes(light_preview_panels(environment_radiance, light, width))

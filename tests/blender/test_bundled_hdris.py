"""Blender's eight bundled HDRIs: the fast projection against the slow per-texel reference.

The reference (shprt_addon.reference.env_projection_reference) is a Python loop over
texels with 6x6 Gauss nodes each, about 0.35 s for 64x32 texels and 30 s for the full
1024x512 at 3 bands. The default run projects all eight reduced to 64x32 (16x16 block
means of the real texels: real content, clamped exactly as the fast path clamps);
the slow run does the full-size file through project_hdri_file, and 128x64 for all.

The reference does not clamp; the fast path clamps negative texels (lossy DWAB
leaves tiny negatives near 0, docs/NOTES-blender.md) and counts them: the reference gets
the clamped pixels, and the count reported must be the count in the file.
"""

import os

import bpy
import numpy as np
import pytest

from shprt_addon.blender.scene.image_pixels import read_image_pixels
from shprt_addon.blender.scene.world_reader import project_hdri_file
from shprt_addon.core.env.projection import project_equirect
from shprt_addon.reference.env_projection_reference import project_equirect_by_texel_quadrature

pytestmark = pytest.mark.blender

NAMES = ["city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset"]
#: Relative to the largest coefficient: both are float64 sums of the same texel
#: integrals, in a different order (measured 5e-15 at 64x32, 5 bands).
ROUNDING = 1e-12


def hdri_path(name):
    folder = bpy.utils.system_resource('DATAFILES', path="studiolights/world")
    return os.path.join(folder, f"{name}.exr")


def test_the_eight_hdris_are_bundled():
    folder = bpy.utils.system_resource('DATAFILES', path="studiolights/world")
    assert sorted(f[:-4] for f in os.listdir(folder) if f.endswith(".exr")) == NAMES


def load_pixels(name):
    image = bpy.data.images.load(hdri_path(name), check_existing=True)
    pixels, notes = read_image_pixels(image)
    assert image.is_float and pixels.shape == (512, 1024, 4) and notes == []
    return pixels[..., :3]


def block_mean(pixels, factor):
    h, w, c = pixels.shape
    return pixels.reshape(h // factor, factor, w // factor, factor, c).mean(axis=(1, 3))


def check_against_reference(pixels, bands):
    fast = project_equirect(pixels, bands)
    reference = project_equirect_by_texel_quadrature(np.maximum(pixels, 0.0), bands)
    scale = np.abs(reference).max()
    assert np.abs(fast.coefficients - reference).max() < ROUNDING * scale
    return fast


@pytest.mark.parametrize("name", NAMES)
def test_reduced_hdri_fast_path_matches_reference(addon, name):
    """64x32 block means of each HDRI, 5 bands: the fast separable path equals the texel quadrature."""
    check_against_reference(block_mean(load_pixels(name), 16), 5)


@pytest.mark.parametrize("name", NAMES)
def test_hdri_file_projection_counts_the_files_negative_texels(addon, name):
    """project_hdri_file on the full file: the fast core's answer, and the file's own negative count.

    (Not bit-equal: the reader turns the light by the identity through an SH rotation,
    a least-squares fit exact to rounding.)
    """
    pixels = load_pixels(name)
    light = project_hdri_file(hdri_path(name), 3)
    expected = project_equirect(pixels, 3).coefficients
    assert np.abs(light.coefficients - expected).max() < ROUNDING * np.abs(expected).max()
    negatives = int(np.count_nonzero(pixels < 0))
    if negatives:
        assert light.notes == [f"image '{name}.exr': {negatives} negative texel channel(s) clamped to 0"]
    else:
        assert light.notes == []


@pytest.mark.slow
def test_full_size_hdri_file_matches_reference(addon):
    """forest.exr at its full 1024x512 through project_hdri_file, 3 bands (about 30 s of reference)."""
    pixels = load_pixels("forest")
    light = project_hdri_file(hdri_path("forest"), 3)
    reference = project_equirect_by_texel_quadrature(np.maximum(pixels, 0.0), 3)
    assert np.abs(light.coefficients - reference).max() < ROUNDING * np.abs(reference).max()


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_half_reduced_hdri_fast_path_matches_reference(addon, name):
    """128x64 (8x8 block means), 5 bands: about 1.4 s of reference each."""
    check_against_reference(block_mean(load_pixels(name), 8), 5)

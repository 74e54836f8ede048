"""Texel bakes (blender/bake/texel_bake.py): known answers on open and shadowed planes, images and margins,
determinism, and bad input through the command line."""

import os

import bpy
import numpy as np
import pytest

from shprt_addon.core.bake.transfer import AO_NORMALISER
from bake_scenes import run_cli, save_blend, read_json
from texel_scenes import image_rgba, texel_bake, texel_transfer, uv_grid, uv_sphere

pytestmark = pytest.mark.blender

#: An open plane's transfer is exact whatever the ray count (the unoccluded-exact estimator),
#: up to float32 storage in the image.
OPEN_TOLERANCE = 1e-6


def test_open_plane_texels_hold_the_exact_open_transfer(scene):
    plane = uv_grid(scene, segments=4)
    result = texel_bake([plane], width=16, dilate=0)
    t, filled = texel_transfer("grid")
    assert filled.all()                               # the grid's UVs cover the whole square
    ao = t[..., 0] / AO_NORMALISER
    np.testing.assert_allclose(ao, 1.0, atol=OPEN_TOLERANCE)
    report = result.objects[0].as_report()
    assert report["covered_texels"] == 256 and report["target"] == "texels"
    assert plane.data["shprt_texels"]["maps"] == ["grid_SHPRT_T0", "grid_SHPRT_T1", "grid_SHPRT_T2"]
    assert "SHPRT_T0" not in plane.data.attributes    # a texel bake writes images, not attributes

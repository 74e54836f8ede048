"""The texel preview (blender/preview/texel_material.py): Cycles renders the maps as the numpy sum,
and a UV-unwrapped sphere and cube show no dark seams (the islands' margins)."""

import math

import bpy
import numpy as np
import pytest

from bake_scenes import render_exact_exr

from shprt_addon.blender.preview.material import preview_material, update_preview_light
from shprt_addon.blender.preview.texel_material import assign_texel_preview
from shprt_addon.blender.scene.light_store import store_light
from bake_scenes import bake, cube
from texel_scenes import smart_unwrap, texel_bake, texel_transfer, uv_grid, uv_sphere

pytestmark = pytest.mark.blender

BASE = 0.8
#: As in test_preview.py: pixel centres within 0.005 px of the texel centres, float32 sums.
PIXEL_TOLERANCE = 2e-3
MAP = 16


def light_coefficients():
    """A white ambient light brighter from above and from +X (9 rows of RGB)."""
    light = np.zeros((9, 3))
    light[0], light[2], light[3] = 1.0, 0.6, 0.3
    return light


def render(scene, tmp_path, width, height, camera):
    scene.camera = camera
    scene.render.film_transparent = True          # alpha marks the object's pixels
    return render_exact_exr(scene, tmp_path / "render.exr", width, height)


def camera(scene, location, rotation, ortho_scale=None):
    data = bpy.data.cameras.new("cam")
    if ortho_scale is not None:
        data.type, data.ortho_scale = 'ORTHO', ortho_scale
    obj = bpy.data.objects.new("cam", data)
    obj.location, obj.rotation_euler = location, rotation
    scene.collection.objects.link(obj)
    return obj


def test_cycles_render_of_the_texel_preview_equals_the_maps_sum(scene, tmp_path):
    """From straight above, one pixel per texel centre: each pixel is (sum_k L_k T_k) / pi * 0.8 of its texel."""
    plane = uv_grid(scene, segments=4)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    light = light_coefficients()
    store_light(scene, light)
    texel_bake([plane], width=MAP, rays=64)
    update_preview_light(light)
    assign_texel_preview(plane)
    roof.hide_render = True
    got = render(scene, tmp_path, MAP, MAP, camera(scene, (0, 0, 5), (0, 0, 0), ortho_scale=2.0))[..., :3]
    t, _ = texel_transfer("grid")
    expected = np.maximum(t.reshape(-1, 9) @ light, 0).reshape(MAP, MAP, 3) / math.pi * BASE
    assert expected.min() < 0.8 * expected.max()           # the roof's shadow is in the picture
    np.testing.assert_allclose(got, expected, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * expected.max())


#: A pixel shows a dark seam when the texel preview is this much (of the brightest pixel) below
#: the vertex preview of the same bake settings: far above the two bakes' noise at 64 rays (the
#: texel-versus-vertex RMS at 256 rays is 0.0046 in AO), far below an empty texel's pull (a
#: texel read half from an empty neighbour is darker by half its value).
SEAM_DROP = 0.15

#: Share of the object's pixels that may be that much darker (silhouette pixels, where the two
#: renders' edges differ by a fraction of a pixel).
SEAM_SHARE = 0.01


def seam_share(scene, tmp_path, obj, dilate):
    """Share of obj's pixels where the texel preview is SEAM_DROP darker than the vertex preview."""
    light = light_coefficients()
    store_light(scene, light)
    view = camera(scene, (2.2, -2.2, 1.8), (math.radians(60), 0, math.radians(45)))
    bake([obj], rays=64)
    update_preview_light(light)
    obj.data.materials.clear()
    obj.data.materials.append(preview_material())
    vertex = render(scene, tmp_path, 96, 96, view)
    texel_bake([obj], width=128, rays=64, dilate=dilate)
    assign_texel_preview(obj)
    texel = render(scene, tmp_path, 96, 96, view)
    on = (vertex[..., 3] > 0.999) & (texel[..., 3] > 0.999)
    luminance = lambda p: p[..., :3].mean(axis=-1)
    drop = (luminance(vertex) - luminance(texel))[on] / luminance(vertex)[on].max()
    return float(np.mean(drop > SEAM_DROP)), int(on.sum())


@pytest.mark.parametrize("shape", ["sphere", "cube"])
def test_no_dark_seams_on_unwrapped_meshes_with_the_margin(scene, tmp_path, shape):
    obj = smart_unwrap(uv_sphere(scene, segments=24, rings=12) if shape == "sphere" else cube(scene, size=1.0))
    share, pixels = seam_share(scene, tmp_path, obj, dilate=None)
    print(f"{shape}: {share:.4f} of {pixels} pixels darker by > {SEAM_DROP} with the default margin")
    assert pixels > 500 and share <= SEAM_SHARE          # the object fills a good part of the view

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
from texel_scenes import image_rgba, smart_unwrap, texel_bake, texel_transfer, uv_grid, uv_sphere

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


# --------------------------------------------------------------------------- decoded and difference modes

def codes_decoded(object_name, codec):
    """(MAP, MAP, 9) float64: numpy's decode (Codec.decode) of the bytes in <object>_SHPRT_Q*."""
    from shprt_addon.core.texels.maps import codes_from_packed_maps
    maps = [np.round(image_rgba(f"{object_name}_SHPRT_Q{j}") * 255).astype(np.uint8).reshape(-1, 4)
            for j in range(-(-codec.bytes_per_vertex // 4))]
    return codec.decode(codes_from_packed_maps(maps, codec.bytes_per_vertex)).reshape(MAP, MAP, 9)


#: M4's coarse fields (3 to 5 bits) make its decoded shading differ from the float shading by
#: at least this much (of the brightest pixel) somewhere (1.7 % on this plate): five times the
#: pixel tolerance, so a Decoded mode that still showed the float maps would fail.
VISIBLE_CODEC_ERROR = 5 * PIXEL_TOLERANCE


def test_cycles_render_of_decoded_and_difference_modes_equals_numpys_decode(scene, tmp_path):
    """One pixel per texel centre: Decoded shows sum_k L_k d_k of the texel's decoded code (d: numpy's
    decode of the code map's bytes), Difference |decoded - float| x 10, each / pi x 0.8."""
    from shprt_addon.blender.preview.material import DIFFERENCE_GAIN
    from shprt_addon.core.codec.compression import CompressionSettings, codec_from_metadata
    plane = uv_grid(scene, segments=4)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    light = light_coefficients()
    store_light(scene, light)
    texel_bake([plane], width=MAP, rays=64, compression=CompressionSettings("M4"))
    update_preview_light(light)
    assign_texel_preview(plane)
    roof.hide_render = True
    view = camera(scene, (0, 0, 5), (0, 0, 0), ortho_scale=2.0)
    codec = codec_from_metadata(plane.data["shprt_texels"]["codec"].to_dict())
    shade = lambda t: np.maximum(t.reshape(-1, 9) @ light, 0).reshape(MAP, MAP, 3)
    decoded_e = shade(codes_decoded("grid", codec))
    float_e = shade(texel_transfer("grid")[0])
    expected = {"DECODED": decoded_e / math.pi * BASE,
                "DIFFERENCE": np.abs(decoded_e - float_e) * DIFFERENCE_GAIN / math.pi * BASE}
    assert np.abs(decoded_e - float_e).max() > VISIBLE_CODEC_ERROR * float_e.max()
    for mode, want in expected.items():
        scene.shprt.preview_mode = mode              # the panel's Preview Mode (its update sets the groups)
        got = render(scene, tmp_path, MAP, MAP, view)[..., :3]
        np.testing.assert_allclose(got, want, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * expected["DECODED"].max(),
                                   err_msg=mode)
    assert tuple(bpy.data.images["grid_SHPRT_D0"].size) == (MAP, MAP)


def test_render_preview_modes_of_texel_bakes_through_the_command_line(scene, tmp_path):
    """render-preview --mode decoded|difference renders an M2 texel bake; a float texel bake is refused by name."""
    from bake_scenes import run_cli, save_blend
    uv_grid(scene, "plate", segments=2)
    cam = camera(scene, (0, 0, 5), (0, 0, 0), ortho_scale=2.0)
    scene.camera = cam
    store_light(scene, light_coefficients())
    blend = save_blend(tmp_path / "plate.blend")
    baked = {}
    for method in ("float", "M2"):
        baked[method] = tmp_path / f"{method}.blend"
        result = run_cli("bake", blend, "--target", "texels", "--resolution", "8", "--rays", "8", "--method", method,
                         "--save", baked[method])
        assert result.returncode == 0, result
    for mode in ("decoded", "difference"):
        out = tmp_path / f"{mode}.png"
        result = run_cli("render-preview", baked["M2"], "--out", out, "--width", 8, "--samples", 1, "--mode", mode)
        assert result.returncode == 0, result
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = tmp_path / "refused.png"
    result = run_cli("render-preview", baked["float"], "--out", out, "--mode", "decoded")
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert "quantized" in result.errors[0] and "'plate'" in result.errors[0], result.errors
    assert not out.exists()
    # A code map removed after the bake: Decoded is refused naming the object and the map; Float still renders.
    bpy.ops.wm.open_mainfile(filepath=str(baked["M2"]))
    bpy.data.images.remove(bpy.data.images["plate_SHPRT_Q0"])
    broken = save_blend(tmp_path / "broken.blend")
    result = run_cli("render-preview", broken, "--out", out, "--mode", "decoded", "--width", 8, "--samples", 1)
    assert result.returncode == 2 and len(result.errors) == 1, result
    assert "'plate'" in result.errors[0] and "plate_SHPRT_Q0" in result.errors[0], result.errors
    assert not out.exists()
    result = run_cli("render-preview", broken, "--out", out, "--width", 8, "--samples", 1)
    assert result.returncode == 0 and out.exists(), result

"""Texel bakes with bounces (bake --target texels --bounces N): RGB maps <object>_SHPRT_TR*, _TG*, _TB*."""

import json

import bpy
import numpy as np
import pytest

from shprt_addon.blender.scene.attributes import read_rgb_transfer
from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.core.bake.transfer import AO_NORMALISER
from shprt_addon.core.texels.normal_maps import sample_bilinear
from bake_scenes import bake, save_blend
from bounce_scenes import diffuse_material
from texel_scenes import (image_rgba, sphere_corner_uvs, sphere_over_red_floor, texel_bake, texel_transfer, uv_grid,
                          uv_sphere)

pytestmark = pytest.mark.blender

RED, WHITE = (0.9, 0.1, 0.1), (0.8, 0.8, 0.8)


def rgb_maps(name, maps=3):
    """(h, w, 9, 3) float64: the RGB maps of object ``name`` (coefficient, channel)."""
    return np.stack([np.concatenate([image_rgba(f"{name}_SHPRT_T{c}{i}")[..., :3] for i in range(maps)], axis=2)
                     for c in "RGB"], axis=3).astype(np.float64)


def ball_over_red_plane(scene, segments=16, rings=8):
    plane = uv_grid(scene, "plane", segments=4, size=4.0, location=(0, 0, 0))
    plane.data.materials.append(diffuse_material("red", RED))
    ball = uv_sphere(scene, "ball", segments=segments, rings=rings, radius=0.5, location=(0, 0, 0.6))
    ball.data.materials.append(diffuse_material("white", WHITE))
    bpy.context.view_layer.update()
    return ball, plane


def test_albedo_zero_gives_rgb_maps_equal_to_the_direct_maps_and_the_bounce_free_bake(scene):
    ball, _plane = ball_over_red_plane(scene)
    texel_bake([ball], width=32, rays=32)
    plain, filled = texel_transfer("ball")
    result = texel_bake([ball], width=32, rays=32, bounces=BounceSettings(2), albedo=(0.0, 0.0, 0.0))
    direct, filled_again = texel_transfer("ball")
    assert np.array_equal(direct, plain) and np.array_equal(filled, filled_again)  # T*: the direct transfer
    rgb = rgb_maps("ball")
    for c in range(3):
        assert np.array_equal(rgb[..., c], direct)
        assert np.array_equal(image_rgba(f"ball_SHPRT_T{'RGB'[c]}0")[..., 3] > 0, filled)
    assert result.bounces == 2 and result.bounces_done == 2
    report = result.objects[0].as_report()
    assert report["rgb_maps"] == [f"ball_SHPRT_T{c}{i}" for c in "RGB" for i in range(3)]
    assert len(report["energy_per_bounce"]) == 3 and not any(any(e) for e in report["energy_per_bounce"][1:])
    metadata = ball.data["shprt_texels"]
    assert metadata["bounces"] == 2 and list(metadata["rgb_maps"]) == report["rgb_maps"]
    assert not any("_SHPRT_TR" in m for m in metadata["maps"])      # maps: the direct and code maps only
    assert "SHPRT_TR0" not in ball.data.attributes                   # nothing written per vertex


def test_denoise_filters_the_rgb_maps_with_the_direct_maps_weights(scene):
    """--denoise with bounces: with albedo 0 each RGB map is the direct map before the filter, and the filter
    weighs every map alike (from the direct AO), so after it they are still equal bit for bit; and it did
    filter (the direct maps differ from the plain bake's)."""
    ball, _plane = ball_over_red_plane(scene)
    texel_bake([ball], width=32, rays=32)
    plain, _ = texel_transfer("ball")
    texel_bake([ball], width=32, rays=32, bounces=BounceSettings(1), albedo=(0.0, 0.0, 0.0), denoise=True)
    direct, _ = texel_transfer("ball")
    assert not np.array_equal(direct, plain)
    rgb = rgb_maps("ball")
    for c in range(3):
        assert np.array_equal(rgb[..., c], direct)


def test_red_plane_bleeds_red_onto_the_balls_texels_near_it(scene):
    ball, _plane = ball_over_red_plane(scene)
    result = texel_bake([ball], width=32, rays=64, bounces=BounceSettings(1))
    direct, filled = texel_transfer("ball")
    bounce = rgb_maps("ball")[..., 0, :] - direct[..., :1]                       # (h, w, 3): T_0 per channel
    # bmesh's sphere UVs: v = 0 at the south pole, the side facing the plane.
    lower = filled.copy()
    lower[lower.shape[0] // 3:] = False
    assert np.all(bounce[filled] >= -1e-6)
    red, green = bounce[lower][:, 0].mean(), bounce[lower][:, 1].mean()
    print(f"bounce T_0 on the lower third: red {red:.4f}, green {green:.4f}")
    assert red > 0.05 and red > 5 * green
    energy = result.objects[0].as_report()["energy_per_bounce"]
    assert energy[1][0] > 3 * energy[1][1]


#: Rays per point in the texel-versus-vertex comparison with bounces.
COMPARE_RAYS = 128

#: RMS of the texel RGB total read at the vertices' UVs against the vertex bounce bake, in T_0 / pi
#: (AO units): the direct part as in test_bake_texels_proof's TEXEL_VERTEX_RMS (two estimates
#: differ by at most sqrt(0.5 / R) = 0.063 at R = 128 for Monte Carlo rays, the Fibonacci sampler
#: much less, measured 0.0046 at 256), the bounce adding its own noise at a fraction of its
#: size; 0.02 holds them with room, while a texel bake without the bounce (red bounce T_0 / pi
#: ~0.1 below the ball) fails it.
TEXEL_VERTEX_RGB_RMS = 0.02


def test_texel_bounces_read_at_vertex_uvs_agree_with_the_vertex_bounce_bake(scene):
    sphere, _ = sphere_over_red_floor(scene)
    bake([sphere], rays=COMPARE_RAYS, bounces=BounceSettings(2))
    vertex = read_rgb_transfer(sphere.data, 3)[:, 0, :] / AO_NORMALISER          # (v, 3) T_0 / pi
    texel_bake([sphere], width=256, rays=COMPARE_RAYS, bounces=BounceSettings(2))
    rgb = rgb_maps("sphere")[..., 0, :] / AO_NORMALISER                            # (h, w, 3)
    uv, corners, inner = sphere_corner_uvs(sphere)
    read = sample_bilinear(rgb, uv)
    difference = read[inner] - vertex[corners[inner]]
    rms = np.sqrt(np.mean(difference ** 2, axis=0))
    bounce = vertex[:, 0] - vertex[:, 1]
    print(f"texel vs vertex RGB T_0/pi with 2 bounces: RMS R {rms[0]:.4f} G {rms[1]:.4f} B {rms[2]:.4f}, "
          f"max {np.abs(difference).max():.4f} over {inner.sum()} corners; red-minus-green up to {bounce.max():.3f}")
    assert bounce.max() > 0.05                      # the red floor's bounce is really there
    assert np.all(rms < TEXEL_VERTEX_RGB_RMS)


@pytest.fixture
def saved_scene(scene, tmp_path):
    ball_over_red_plane(scene, segments=12, rings=6)
    return save_blend(tmp_path / "scene.blend")


def test_cli_writes_rgb_maps_as_openexr_and_reports_the_bounces(saved_scene, tmp_path, cli):
    images, report = tmp_path / "maps", tmp_path / "r.json"
    run = cli("bake", saved_scene, "--objects", "ball", "--target", "texels", "--resolution", "16", "--rays", "16",
              "--bounces", "2", "--save-images", images, "--report", report, "--save", tmp_path / "out.blend")
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    assert data["bounces"] == 2 and data["bounces_done"] == 2 and data["target"] == "texels"
    entry = data["objects"][0]
    assert entry["rgb_maps"] == [f"ball_SHPRT_T{c}{i}" for c in "RGB" for i in range(3)]
    assert len(entry["energy_per_bounce"]) == 3 and entry["energy_per_bounce"][1][0] > entry["energy_per_bounce"][1][1]
    written = sorted(p.name for p in images.iterdir())
    assert written == sorted([f"ball_SHPRT_T{i}.exr" for i in range(3)] + [f"{n}.exr" for n in entry["rgb_maps"]])


def codes_of(names, byte_count):
    """(texels, bytes) uint8 codes from code images ``names`` (bytes 4j .. 4j + 3 in image j)."""
    from shprt_addon.core.texels.maps import codes_from_packed_maps
    planes = [np.round(image_rgba(n).reshape(-1, 4) * 255).astype(np.uint8) for n in names]
    return codes_from_packed_maps(planes, byte_count)


@pytest.mark.parametrize("rgb_codec", ["3x48", "48+565"])
def test_packed_method_writes_rgb_code_maps_that_decode_to_the_rgb_maps(scene, rgb_codec):
    """With a packed method the RGB maps are also packed as RGB codes <object>_SHPRT_QR0.. (or _QM0..), the
    vertex RGB codes' layout: numpy's RGBCodec.decode of the code maps gives the RGB maps within the codec's
    error (half a step per uniform field for 3x48), and the report has the RGB codes' figures."""
    from shprt_addon.core.codec.compression import CompressionSettings
    from shprt_addon.core.codec.rgb_codecs import rgb_codec_from_metadata
    from shprt_addon.blender.scene.light_store import store_light
    ball, _plane = ball_over_red_plane(scene)
    light = np.zeros((9, 3))
    light[0] = 1.0
    result = texel_bake([ball], width=16, rays=32, bounces=BounceSettings(1), light=light,
                        compression=CompressionSettings("M2", rgb_codec=rgb_codec))
    metadata = ball.data["shprt_texels"].to_dict()
    codec = rgb_codec_from_metadata(metadata["rgb_codec"])
    streams = {stream: codes_of(names, codec.stream_bytes(stream)) for stream, names in metadata["rgb_code_maps"].items()}
    assert list(streams) == (["M"] if rgb_codec == "48+565" else ["R", "G", "B"])
    assert not any("_SHPRT_QR" in m or "_SHPRT_QM" in m for m in metadata["maps"])
    _direct, filled = texel_transfer("ball")
    decoded = codec.decode(streams)[filled.ravel()]
    expected = rgb_maps("ball").reshape(-1, 9, 3)[filled.ravel()]
    if rgb_codec == "3x48":
        for c, stream in enumerate("RGB"):
            steps = np.array([max(x, 1e-9) for x in metadata["rgb_codec"]["streams"][stream]["step"]])
            assert np.all(np.abs(decoded[:, :, c] - expected[:, :, c]) <= 0.5 * steps + 1e-6)
    report = result.objects[0].as_report()
    assert report["rgb_codec"] == rgb_codec and report["rgb_bytes_per_vertex"] == codec.bytes_per_vertex
    # The report's shaded RMS is numpy's over the covered texels (every texel is designed on at this size).
    e, e_hat = expected[:, 0, :], decoded[:, 0, :]
    rms = np.sqrt(np.mean((e_hat - e) ** 2)) * 100 / np.abs(e).mean()
    assert abs(report["rgb_shaded_rms_percent"] - rms) < 1e-6 * max(rms, 1.0)
    print(f"{rgb_codec}: RGB shaded RMS {rms:.3f} % (ambient light, 16^2, 32 rays)")


def test_the_bake_operator_gathers_the_panel_bounces_into_texel_maps(scene):
    ball, plane = ball_over_red_plane(scene, segments=12, rings=6)
    ball.data.materials[0] = diffuse_material("green", (0.1, 0.8, 0.1))
    for obj in scene.objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = ball
    settings = scene.shprt
    settings.bake_target = 'TEXELS'
    settings.texel_width = settings.texel_height = 16
    settings.rays, settings.bounces = 16, 1
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert ball.data["shprt_texels"]["bounces_done"] == 1
    assert bpy.data.images["ball_SHPRT_TR0"].size[:] == (16, 16) and "SHPRT_TR0" not in ball.data.attributes
    # The bake showed its texel previews (linked to the objects): baking again reads the green ball's own
    # material under its preview, not the preview's emission (no colour to read: the grey fallback), so
    # the plane's bounce off the ball stays green and its maps the same bits.
    assert ball.material_slots[0].material.name.startswith("SHPRT Texel Preview")
    first = rgb_maps("plane").copy()
    direct, filled = texel_transfer("plane")
    bounce = first[filled][:, 0, :] - direct[filled][:, :1]
    assert bounce[:, 1].sum() > 3 * bounce[:, 0].sum()                 # green from the ball
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert np.array_equal(rgb_maps("plane"), first)
    settings.method = 'M2'
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert bpy.data.images["ball_SHPRT_QR0"].size[:] == (16, 16)


def test_a_cancelled_texel_bounce_bake_leaves_the_previous_maps(scene):
    from shprt_addon.core.bake.transfer import BakeCancelled
    ball, _plane = ball_over_red_plane(scene, segments=12, rings=6)
    texel_bake([ball], width=8, rays=16, bounces=BounceSettings(1))
    before = rgb_maps("ball").copy()
    calls = []

    def cancel_in_the_texels():
        calls.append(1)
        return len(calls) > 1          # past the first check
    with pytest.raises(BakeCancelled):
        texel_bake([ball], width=8, rays=32, bounces=BounceSettings(2), should_cancel=cancel_in_the_texels)
    assert np.array_equal(rgb_maps("ball"), before)


def test_cycles_render_of_the_texel_preview_shows_the_rgb_maps(scene, tmp_path):
    """From straight above, one pixel per texel centre: each pixel is E_c / pi * 0.8 of its texel with
    E_c = sum_k L_k,c T_k,c of the RGB maps (a red roof's bleed in it), not the direct maps' sum."""
    import math
    from shprt_addon.blender.preview.material import update_preview_light
    from shprt_addon.blender.preview.texel_material import assign_texel_preview
    from shprt_addon.blender.scene.light_store import store_light
    from test_texel_preview import BASE, MAP, PIXEL_TOLERANCE, camera, light_coefficients, render
    plane = uv_grid(scene, segments=4)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    roof.data.flip_normals()                          # facing down, onto the plate
    roof.data.materials.append(diffuse_material("red", RED))
    light = light_coefficients()
    store_light(scene, light)
    texel_bake([plane], width=MAP, rays=64, bounces=BounceSettings(1))
    update_preview_light(light)
    assign_texel_preview(plane)
    roof.hide_render = True
    got = render(scene, tmp_path, MAP, MAP, camera(scene, (0, 0, 5), (0, 0, 0), ortho_scale=2.0))[..., :3]
    rgb = rgb_maps("grid").reshape(-1, 9, 3)
    expected = np.maximum(np.einsum("tkc,kc->tc", rgb, light), 0).reshape(MAP, MAP, 3) / math.pi * BASE
    direct = np.maximum(texel_transfer("grid")[0].reshape(-1, 9) @ light, 0).reshape(MAP, MAP, 3) / math.pi * BASE
    assert np.abs(expected - direct).max() > 20 * PIXEL_TOLERANCE * expected.max()   # the bleed shows
    np.testing.assert_allclose(got, expected, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * expected.max())


def test_gltf_carries_the_rgb_maps_as_rgb_codes_that_decode_to_the_gltf_frame_rgb(saved_scene, tmp_path, cli,
                                                                                  validator):
    """bake --target texels --bounces --gltf: extras.shprt.rgb_codes and maps.rgb_textures (NEAREST PNGs in
    the buffer) decode, by numpy's RGBCodec.decode, to the RGB maps turned into glTF's frame, within half
    a step of each stream's uniform fields; the Khronos validator accepts the file."""
    from gltf_files import Glb, validate
    from test_gltf_texel_maps import BLENDER_TO_GLTF, decode_png
    from shprt_addon.core.codec.rgb_codecs import rgb_codec_from_metadata
    from shprt_addon.core.sh.rotation import sh_rotation_matrix
    from shprt_addon.core.texels.maps import codes_from_packed_maps
    glb_path, baked = tmp_path / "ball.glb", tmp_path / "out.blend"
    run = cli("bake", saved_scene, "--objects", "ball", "--target", "texels", "--resolution", "16x8", "--rays", "32",
              "--bounces", "1", "--gltf", glb_path, "--save", baked)
    assert run.returncode == 0, run.stderr
    glb = Glb(str(glb_path))
    extras = next(m for m in glb.json["meshes"] if m["name"] == "ball")["extras"]["shprt"]
    rgb_codec = rgb_codec_from_metadata(extras["rgb_codes"])
    streams = {}
    for stream, indices in extras["maps"]["rgb_textures"].items():
        images = []
        for index in indices:
            texture = glb.json["textures"][index]
            sampler = glb.json["samplers"][texture["sampler"]]
            assert sampler["magFilter"] == sampler["minFilter"] == 9728          # NEAREST: codes
            view = glb.json["bufferViews"][glb.json["images"][texture["source"]]["bufferView"]]
            png = glb.bin[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
            images.append(decode_png(png)[::-1].reshape(-1, 4))
        streams[stream] = codes_from_packed_maps(images, rgb_codec.stream_bytes(stream))
    decoded = rgb_codec.decode(streams)                                             # (texels, 9, 3)
    bpy.ops.wm.open_mainfile(filepath=str(baked))
    _direct, filled = texel_transfer("ball")
    rotation = sh_rotation_matrix(BLENDER_TO_GLTF, 3)
    expected = np.einsum("tkc,jk->tjc", rgb_maps("ball").reshape(-1, 9, 3), rotation)
    inside = filled.ravel()
    for c, stream in enumerate("RGB"):
        steps = np.array([max(x, 1e-9) for x in extras["rgb_codes"]["streams"][stream]["step"]])
        error = np.abs(decoded[inside, :, c] - expected[inside, :, c])
        assert np.all(error <= 0.5 * steps + 1e-6), (stream, error.max(axis=0))
    assert np.abs(decoded[inside, 0, 0] - decoded[inside, 0, 1]).max() > 0.05     # the red bleed survives
    report = validate(validator, [str(glb_path)], str(tmp_path))[str(glb_path)]
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"]
    # A packed bake's own RGB codec goes into the file (designed again in glTF's frame).
    packed = tmp_path / "packed.glb"
    run = cli("bake", saved_scene, "--objects", "ball", "--target", "texels", "--resolution", "16x8", "--rays", "32",
              "--bounces", "1", "--method", "M2", "--rgb-codec", "48+565", "--gltf", packed)
    assert run.returncode == 0, run.stderr
    extras = next(m for m in Glb(str(packed)).json["meshes"] if m["name"] == "ball")["extras"]["shprt"]
    assert extras["rgb_codes"]["rgb_codec"] == "48+565" and list(extras["maps"]["rgb_textures"]) == ["M"]


def test_two_objects_baked_together_each_get_their_own_bleed(scene):
    """Ball and red plane texel-baked together with one bounce: the ball bleeds red; the plane, lit by
    light bounced off the white ball (its one-bounce source is the ball's direct transfer, the same in
    every channel, times a grey albedo), gets a bounce equal in the three channels."""
    ball, plane = ball_over_red_plane(scene, segments=12, rings=6)
    result = texel_bake([ball, plane], width=16, rays=32, bounces=BounceSettings(1))
    assert [o.name for o in result.objects] == ["ball", "plane"]
    ball_direct, ball_filled = texel_transfer("ball")
    ball_bounce = rgb_maps("ball")[..., 0, :] - ball_direct[..., :1]
    assert ball_bounce[ball_filled][:, 0].sum() > 5 * ball_bounce[ball_filled][:, 1].sum()
    plane_direct, plane_filled = texel_transfer("plane")
    plane_rgb = rgb_maps("plane")[plane_filled]
    assert np.array_equal(plane_rgb[..., 0], plane_rgb[..., 1]) and np.array_equal(plane_rgb[..., 1], plane_rgb[..., 2])
    assert (plane_rgb[:, 0, 0] - plane_direct[plane_filled][:, 0]).max() > 0.01      # the ball's bounce is there


def test_cli_surface_error_with_bounces_measures_the_direct_maps(saved_scene, tmp_path, cli):
    report = tmp_path / "r.json"
    run = cli("bake", saved_scene, "--objects", "ball", "--target", "texels", "--resolution", "16", "--rays", "16",
              "--bounces", "1", "--surface-error", "50", "--report", report, "--save", tmp_path / "out.blend")
    assert run.returncode == 0, run.stderr
    entry = json.loads(report.read_text())["objects"][0]
    assert entry["surface_error"]["points"] > 0 and entry["rgb_maps"]


def test_cycles_render_of_decoded_and_difference_modes_shows_the_rgb_codes(scene, tmp_path):
    """A packed texel bake with bounces: Decoded shows E_c of numpy's decode of the RGB code maps per texel
    (Closest), Difference |decoded - RGB float| x 10, each / pi x 0.8 (one Cycles pixel per texel centre)."""
    import math
    from shprt_addon.blender.preview.material import DIFFERENCE_GAIN, update_preview_light
    from shprt_addon.blender.preview.texel_material import assign_texel_preview
    from shprt_addon.blender.scene.light_store import store_light
    from shprt_addon.core.codec.compression import CompressionSettings
    from shprt_addon.core.codec.rgb_codecs import rgb_codec_from_metadata
    from test_texel_preview import BASE, MAP, PIXEL_TOLERANCE, camera, light_coefficients, render
    plane = uv_grid(scene, segments=4)
    roof = uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    roof.data.flip_normals()
    roof.data.materials.append(diffuse_material("red", RED))
    light = light_coefficients()
    store_light(scene, light)
    texel_bake([plane], width=MAP, rays=64, bounces=BounceSettings(1), compression=CompressionSettings("M4", rgb_codec="3x32"))
    update_preview_light(light)
    assign_texel_preview(plane)
    roof.hide_render = True
    metadata = plane.data["shprt_texels"].to_dict()
    codec = rgb_codec_from_metadata(metadata["rgb_codec"])
    streams = {s: codes_of(names, codec.stream_bytes(s)) for s, names in metadata["rgb_code_maps"].items()}
    shade = lambda t: np.maximum(np.einsum("tkc,kc->tc", t, light), 0).reshape(MAP, MAP, 3)
    decoded_e = shade(codec.decode(streams))
    float_e = shade(rgb_maps("grid").reshape(-1, 9, 3))
    expected = {"DECODED": decoded_e / math.pi * BASE,
                "DIFFERENCE": np.abs(decoded_e - float_e) * DIFFERENCE_GAIN / math.pi * BASE}
    assert np.abs(decoded_e - float_e).max() > 0.005 * float_e.max()           # the codec's error shows
    for mode, want in expected.items():
        scene.shprt.preview_mode = mode
        got = render(scene, tmp_path, MAP, MAP, camera(scene, (0, 0, 5), (0, 0, 0), ortho_scale=2.0))[..., :3]
        np.testing.assert_allclose(got, want, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * expected["DECODED"].max(),
                                   err_msg=mode)
    assert tuple(bpy.data.images["grid_SHPRT_DR0"].size) == (MAP, MAP)


def test_a_texel_bake_under_its_own_preview_still_follows_the_normal_map(scene):
    """The texel preview linked over the mesh's material (as the panel shows it after a bake): the next
    texel bake still finds the mesh's normal map under it (the same maps), not the preview's nodes."""
    from shprt_addon.blender.preview.texel_material import assign_texel_preview
    from texel_scenes import normal_map_material
    plane = uv_grid(scene, segments=2)
    normal_map_material(plane, (0.5 + 0.5 * np.sin(0.6), 0.5, 0.5 + 0.5 * np.cos(0.6)))
    first_result = texel_bake([plane], width=8, rays=16, occluder_scope="group")
    first, _ = texel_transfer("grid")
    first = first.copy()
    assign_texel_preview(plane)
    assert plane.material_slots[0].material.name.startswith("SHPRT Texel Preview")
    again = texel_bake([plane], width=8, rays=16, occluder_scope="group")
    assert again.objects[0].as_report()["normal_maps"] == first_result.objects[0].as_report()["normal_maps"] == ["bumpy"]
    assert np.array_equal(texel_transfer("grid")[0], first)

"""The RGB transfer's packed codes (issue 14): --bounces with a quantized method writes SHPRT_Q<R|G|B|M>*
and the decoded SHPRT_DR*/DG*/DB*, with the codec's layout in the metadata; the codes read back decode
to the decoded attributes; bad --rgb-codec input is refused by the command line."""

import json

import bpy
import numpy as np
import pytest

from bake_scenes import bake, grid, uv_sphere
from bounce_scenes import diffuse_material
from shprt_addon.blender.scene.attributes import (read_decoded_rgb_transfer, read_rgb_codes, read_rgb_transfer,
                                                  rgb_packed_attribute_names)
from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.core.codec.compression import RGB_CODECS, CompressionSettings
from shprt_addon.core.codec.rgb_codecs import STREAMS, rgb_codec_from_metadata

pytestmark = pytest.mark.blender

#: Decoded transfer is stored as float32 colour attributes: float64 decoding of the codes
#: agrees with it to float32 rounding of the values' size.
FLOAT32_RELATIVE = 1e-6
#: The codes' coefficient error bound per codec, as a fraction of the RGB transfer's largest value:
#: the coarsest field (3 bits of M4, 7 steps) is within half a step of its range; the 48+565 colour
#: adds its own scale error (measured below 0.1 of the largest value on this small scene).
COEFFICIENT_BOUND = {"3x48": 0.15, "3x32": 0.15, "48+565": 0.3}
BYTES = {"3x48": 18, "3x32": 12, "48+565": 8}


def small_scene(scene):
    plane = grid(scene, "plane", segments=4, size=4.0)
    plane.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    ball = uv_sphere(scene, "ball", segments=12, rings=6, radius=0.5, location=(0, 0, 0.6))
    return ball, plane


@pytest.mark.parametrize("codec", RGB_CODECS)
def test_bounces_with_a_packed_method_store_the_rgb_codes(scene, codec):
    ball, _ = small_scene(scene)
    result = bake([ball], rays=32, bounces=BounceSettings(1), compression=CompressionSettings("M2", rgb_codec=codec))
    mesh = ball.data
    layout = mesh["shprt"]["rgb_codec"].to_dict()
    assert layout["rgb_codec"] == codec and layout["bytes_per_vertex"] == BYTES[codec]
    assert sorted(layout["streams"]) == sorted(STREAMS[codec])
    for stream, data in layout["streams"].items():
        for name in rgb_packed_attribute_names(stream, data["bytes"]):
            assert (mesh.attributes[name].data_type, mesh.attributes[name].domain) == ('INT', 'POINT')
    for prefix in ("SHPRT_DR", "SHPRT_DG", "SHPRT_DB"):
        assert all(mesh.attributes[f"{prefix}{j}"].data_type == 'FLOAT_COLOR' for j in range(3))
    assert "SHPRT_Q0" in mesh.attributes and "SHPRT_D0" in mesh.attributes     # the direct codes stay
    decoded = rgb_codec_from_metadata(layout).decode(read_rgb_codes(mesh, layout))
    stored = read_decoded_rgb_transfer(mesh, 3)
    np.testing.assert_allclose(stored, decoded, rtol=0, atol=FLOAT32_RELATIVE * np.abs(decoded).max())
    rgb = read_rgb_transfer(mesh, 3)
    assert np.abs(decoded - rgb).max() < COEFFICIENT_BOUND[codec] * np.abs(rgb).max()
    assert not np.array_equal(decoded[:, :, 0], decoded[:, :, 1])             # the red bounce is kept apart
    report = result.objects[0].as_report()
    assert report["rgb_codec"] == codec and report["rgb_bytes_per_vertex"] == BYTES[codec]


def test_a_float_bake_or_no_bounces_write_no_rgb_codes(scene):
    ball, _ = small_scene(scene)
    bake([ball], rays=32, bounces=BounceSettings(1))
    assert "rgb_codec" not in ball.data["shprt"] and "SHPRT_QR0" not in ball.data.attributes
    bake([ball], rays=32, compression=CompressionSettings("M2"))
    assert "rgb_codec" not in ball.data["shprt"] and "SHPRT_DR0" not in ball.data.attributes


@pytest.fixture
def saved_scene(scene, tmp_path):
    small_scene(scene)
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


@pytest.mark.parametrize("flags, message", [
    (["--rgb-codec", "3x32", "--method", "M2"], "--rgb-codec 3x32 packs the RGB transfer of --bounces"),
    (["--rgb-codec", "48+565", "--bounces", "1"], "with a quantized --method"),
    (["--rgb-codec", "3x16", "--bounces", "1", "--method", "M2"], "invalid choice: '3x16'"),
])
def test_cli_refuses_bad_rgb_codec_settings(saved_scene, tmp_path, cli, flags, message):
    run = cli("bake", saved_scene, "--report", tmp_path / "r.json", *flags)
    assert run.returncode == 2, run.stderr
    assert message in run.stderr
    assert not (tmp_path / "r.json").exists()


def test_cli_packs_the_rgb_transfer_with_the_chosen_codec(saved_scene, tmp_path, cli):
    report = tmp_path / "r.json"
    run = cli("bake", saved_scene, "--objects", "ball", "--rays", "32", "--bounces", "1", "--method", "M4",
              "--rgb-codec", "48+565", "--report", report, "--save", tmp_path / "out.blend")
    assert run.returncode == 0, run.stderr
    data = json.loads(report.read_text())
    entry = data["objects"][0]
    assert data["rgb_codec"] == "48+565" and entry["rgb_codec"] == "48+565" and entry["rgb_bytes_per_vertex"] == 8
    assert entry["bytes_per_vertex"] == 4                  # the direct codes: M4
    assert entry["rgb_shaded_rms_percent"] is None or entry["rgb_shaded_rms_percent"] >= 0


def test_preview_decoded_and_difference_modes_show_the_rgb_codes(scene, tmp_path):
    """A ground baked with bounces beside a red block, M4 and 3x32: DECODED shows E_c / pi * base of the
    decoded RGB transfer (SHPRT_DR/DG/DB), not of the direct decoded SHPRT_D*; DIFFERENCE shows
    |decoded RGB - float RGB| x 10."""
    import math
    from test_preview import BASE, PIXEL_TOLERANCE, interior, render_top_view, vertex_pixels, sky_image
    from bake_scenes import cube, vertex_positions_world
    from shprt_addon.blender.scene.attributes import read_transfer
    from world_scenes import environment_world
    from shprt_addon.blender.preview.material import preview_material, set_preview_mode, update_preview_light
    from shprt_addon.blender.scene.light_store import store_light
    from shprt_addon.blender.scene.world_reader import project_world
    ground = grid(scene, segments=8)
    block = cube(scene, size=0.6, location=(0.3, -0.2, 0.5))
    block.data.materials.append(diffuse_material("red", (0.9, 0.05, 0.05)))
    environment_world(scene, sky_image(), interpolation='Closest')
    light = project_world(scene, 3).coefficients
    store_light(scene, light)
    bake([ground], rays=64, bounces=BounceSettings(1), light=light,
         compression=CompressionSettings("M4", rgb_codec="3x32"))
    update_preview_light(light)
    ground.data.materials.append(preview_material())
    block.hide_render = True
    positions = vertex_positions_world(ground)
    inner = interior(positions)

    def pixels(rgb):
        return np.maximum(np.einsum("ekc,kc->ec", rgb, light), 0)[inner] / math.pi * BASE

    floated = pixels(read_rgb_transfer(ground.data, 3))
    decoded = pixels(read_decoded_rgb_transfer(ground.data, 3))
    direct = read_transfer(ground.data, 3, prefix="SHPRT_D")
    grey = pixels(np.repeat(direct[:, :, None], 3, axis=2))
    assert np.abs(decoded - floated).max() > 1e-3                        # 3x32 really loses something
    assert np.abs(decoded - grey).max() > 20 * PIXEL_TOLERANCE * decoded.max()   # and is not the direct decode
    try:
        set_preview_mode('DECODED')
        got = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
        np.testing.assert_allclose(got, decoded, rtol=PIXEL_TOLERANCE, atol=PIXEL_TOLERANCE * decoded.max())
        set_preview_mode('DIFFERENCE')
        got = vertex_pixels(render_top_view(scene, tmp_path), positions)[inner]
        np.testing.assert_allclose(got, np.abs(decoded - floated) * 10, atol=PIXEL_TOLERANCE * floated.max() * 10)
    finally:
        set_preview_mode('FLOAT')


def test_the_bake_operator_takes_the_panels_rgb_codec(scene):
    ball, _ = small_scene(scene)
    assert scene.shprt.rgb_codec == '3X48'                                 # the core's default
    scene.shprt.rays, scene.shprt.bounces, scene.shprt.method = 32, 1, 'M2'
    scene.shprt.rgb_codec = '48+565'
    for obj in scene.objects:
        obj.select_set(obj == ball)
    bpy.context.view_layer.objects.active = ball
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    assert ball.data["shprt"]["rgb_codec"]["rgb_codec"] == "48+565"
    assert "SHPRT_QM0" in ball.data.attributes and "SHPRT_QR0" not in ball.data.attributes


def test_a_failure_while_writing_the_rgb_codes_leaves_the_previous_bake(scene, monkeypatch):
    """The RGB codes are written with the rest, all or none: a failure while staging the second mesh's
    SHPRT_QR* leaves both meshes with their previous attributes and metadata, and no staging attribute."""
    from bake_scenes import snapshot
    import shprt_addon.blender.scene.attributes as attributes
    ball, plane = small_scene(scene)
    bake([ball, plane], rays=32, compression=CompressionSettings("M2"))
    before = [snapshot(ball.data), snapshot(plane.data)]
    real_stage = attributes._stage

    def failing_stage(mesh, domain, payloads):
        if mesh.name == plane.data.name and "SHPRT_QR0" in payloads:
            raise MemoryError("out of memory while writing the RGB codes")
        return real_stage(mesh, domain, payloads)

    monkeypatch.setattr(attributes, "_stage", failing_stage)
    with pytest.raises(MemoryError):
        bake([ball, plane], rays=32, bounces=BounceSettings(1), compression=CompressionSettings("M2"))
    assert [snapshot(ball.data), snapshot(plane.data)] == before
    for obj in (ball, plane):
        assert "SHPRT_QR0" not in obj.data.attributes and "rgb_codec" not in obj.data["shprt"]
        assert not [a.name for a in obj.data.attributes if a.name.startswith(attributes.STAGING_PREFIX)]

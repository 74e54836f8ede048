"""glTF with the RGB codes (issue 14): a bake with --bounces and a packed method exports _SHPRT_QR0..
(_SHPRT_QM0.. for 48+565) as UNSIGNED_BYTE VEC4 beside _SHPRT_TR*, their layout in extras.shprt.rgb_codes;
the Khronos validator finds no errors; the import hook gives them back, and a second export writes the
first file's bytes again."""

import bpy
import numpy as np
import pytest

from bake_scenes import bake, grid, uv_sphere
from bounce_scenes import diffuse_material
from gltf_files import Glb, export_gltf, validate
from shprt_addon.blender.scene.attributes import (read_decoded_rgb_transfer, read_rgb_codes, read_rgb_transfer,
                                                  rgb_packed_attribute_names)
from shprt_addon.blender.scene.light_store import store_light
from shprt_addon.core.bake.bounces import BounceSettings
from shprt_addon.core.codec.compression import RGB_CODECS, CompressionSettings
from shprt_addon.core.codec.rgb_codecs import STREAMS, rgb_codec_from_metadata

pytestmark = pytest.mark.blender

UNSIGNED_BYTE, FLOAT = 5121, 5126
#: As tests/blender/test_bake_rgb_codes.py: the codes' coefficient error against the float RGB
#: transfer, as a fraction of its largest value.
COEFFICIENT_BOUND = {"3x48": 0.15, "3x32": 0.15, "48+565": 0.3}
#: The written codes' shaded RMS error (% of the mean E) on this small, strongly coloured scene:
#: measured 0.37, 1.8 and 10.2 here (printed); bounds 2-3x that. 48+565 is 5-6% on white objects
#: beside coloured surfaces in docs/NOTES-bounces.md and twice that on this coarse ball.
SHADED_BOUND = {"3x48": 1.0, "3x32": 4.0, "48+565": 20.0}
#: Blender-frame RGB transfer after the turn into glTF's frame and back (two float32 roundings).
TRANSFER_ROUND_TRIP = 1e-6
#: A light with every band, so the rotation into glTF's frame matters.
LIGHT = np.array([[1.0, 0.9, 0.8], [0.3, 0.2, 0.1], [0.6, 0.6, 0.5], [-0.2, 0.1, 0.0], [0.1, 0.05, 0.0],
                  [-0.05, 0.0, 0.1], [0.08, 0.1, 0.0], [0.0, -0.05, 0.02], [0.04, 0.0, -0.03]])


def baked_scene(scene, codec):
    plane = grid(scene, "plane", segments=4, size=4.0)
    plane.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    ball = uv_sphere(scene, "ball", segments=12, rings=6, radius=0.5, location=(0, 0, 0.6))
    store_light(scene, LIGHT)
    bake([ball], rays=32, bounces=BounceSettings(1), light=LIGHT,
         compression=CompressionSettings("M3", rgb_codec=codec))
    return ball


def rgb_codes_of(glb, name, layout):
    attributes = glb.primitive(name)["attributes"]
    streams = {}
    for stream, data in layout["streams"].items():
        columns = []
        for j in range(-(-data["bytes"] // 4)):
            info = glb.accessor_info(attributes[f"_SHPRT_Q{stream}{j}"])
            assert (info["componentType"], info["type"], info.get("normalized", False)) == \
                (UNSIGNED_BYTE, "VEC4", False), info
            columns.append(glb.accessor(attributes[f"_SHPRT_Q{stream}{j}"]))
        streams[stream] = np.concatenate(columns, axis=1)[:, :data["bytes"]]
    return streams


def rgb_float_of(glb, name):
    return np.stack([np.concatenate([glb.attribute(name, f"_SHPRT_{p}{j}") for j in range(3)], axis=1)
                     for p in ("TR", "TG", "TB")], axis=2).astype(np.float64)


@pytest.fixture(scope="module")
def files(tmp_path_factory, addon, gltf_hooks):
    """{codec: (glb path, the ball's Blender-frame RGB transfer)}, one bake and export per codec."""
    folder = tmp_path_factory.mktemp("rgb_codes")
    out = {}
    for codec in RGB_CODECS:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        ball = baked_scene(scene, codec)
        path = folder / f"{codec.replace('+', '_')}.glb"
        assert export_gltf(path) == {'FINISHED'}
        out[codec] = (path, read_rgb_transfer(ball.data, 3))
    return out


@pytest.mark.parametrize("codec", RGB_CODECS)
def test_the_rgb_codes_are_in_the_file_with_their_layout(files, codec):
    glb = Glb(files[codec][0])
    extras = glb.shprt_extras("ball")
    layout = extras["rgb_codes"]
    assert layout["rgb_codec"] == codec and sorted(layout["streams"]) == sorted(STREAMS[codec])
    assert extras["rgb_transfer"] is True and extras["method"] == "M3"
    print(codec, layout["errors"])
    assert layout["errors"]["rgb_shaded_rms_percent"] < SHADED_BOUND[codec]
    for j in range(3):
        info = glb.accessor_info(glb.primitive("ball")["attributes"][f"_SHPRT_TR{j}"])
        assert (info["componentType"], info["type"]) == (FLOAT, "VEC3")
    decoded = rgb_codec_from_metadata(layout).decode(rgb_codes_of(glb, "ball", layout))
    frame = rgb_float_of(glb, "ball")
    assert np.abs(decoded - frame).max() < COEFFICIENT_BOUND[codec] * np.abs(frame).max()
    # Each channel's codes decode to that channel: swapping two gives a larger error.
    swapped = decoded[:, :, ::-1]
    assert np.abs(swapped - frame).max() > np.abs(decoded - frame).max()


def test_the_validator_finds_no_errors(files, validator, tmp_path):
    paths = [path for path, _ in files.values()]
    reports = validate(validator, paths, str(tmp_path))
    for path in paths:
        assert reports[str(path)]["numErrors"] == 0, (path, reports[str(path)]["messages"])


@pytest.mark.parametrize("codec", RGB_CODECS)
def test_import_restores_the_rgb_codes_and_a_second_export_writes_the_same_bytes(scene, gltf_hooks, files,
                                                                               tmp_path, codec):
    path, baked_rgb = files[codec]
    assert bpy.ops.import_scene.gltf(filepath=str(path)) == {'FINISHED'}
    mesh = bpy.data.objects["ball"].data
    rgb = read_rgb_transfer(mesh, 3)
    # The importer keeps the file's vertices (split where the glTF splits them): compare as sets of rows.
    assert rgb.shape[0] >= baked_rgb.shape[0]
    flat = np.round(rgb.reshape(rgb.shape[0], -1), 5)
    assert {tuple(r) for r in np.round(baked_rgb.reshape(baked_rgb.shape[0], -1), 5)} <= {tuple(r) for r in flat}
    layout = mesh["shprt"]["rgb_codec"].to_dict()
    assert layout["rgb_codec"] == codec
    for stream, data in layout["streams"].items():
        assert all(n in mesh.attributes for n in rgb_packed_attribute_names(stream, data["bytes"]))
    decoded = rgb_codec_from_metadata(layout).decode(read_rgb_codes(mesh, layout))
    np.testing.assert_allclose(read_decoded_rgb_transfer(mesh, 3), decoded, atol=1e-6 * np.abs(decoded).max())
    assert np.abs(decoded - rgb).max() < COEFFICIENT_BOUND[codec] * np.abs(rgb).max()
    assert export_gltf(tmp_path / "again.glb") == {'FINISHED'}
    first, again = Glb(path), Glb(tmp_path / "again.glb")
    assert again.shprt_extras("ball") == first.shprt_extras("ball")
    names = sorted(a for a in first.primitive("ball")["attributes"] if a.startswith("_SHPRT_"))
    assert names == sorted(a for a in again.primitive("ball")["attributes"] if a.startswith("_SHPRT_"))
    assert any(n.startswith("_SHPRT_QR") or n.startswith("_SHPRT_QM") for n in names)
    for name in names:
        assert again.attribute("ball", name).tobytes() == first.attribute("ball", name).tobytes(), name


def test_the_export_summary_names_the_rgb_codes(files):
    from shprt_addon.blender.export.gltf_export import export_summary
    extras = Glb(files["3x32"][0]).shprt_extras("ball")
    line = export_summary("ball", extras)
    assert "RGB transfer 3x32 (12 bytes)" in line and "% of the mean" in line

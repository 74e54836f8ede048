"""glTF export of texel maps (blender/export/gltf_texel_maps.py): PNG code textures with matching samplers,
bound through meshes[i].extras.shprt.maps, that decode to the glTF-frame transfer; the validator accepts them."""

import struct
import zlib

import numpy as np
import pytest

from shprt_addon.core.codec.compression import codec_from_metadata
from shprt_addon.core.sh.rotation import sh_rotation_matrix
from shprt_addon.core.texels.maps import codes_from_packed_maps
from bake_scenes import run_cli, save_blend
from gltf_files import Glb, validate
from texel_scenes import texel_bake, texel_transfer, uv_grid

pytestmark = pytest.mark.blender

BLENDER_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def decode_png(data):
    """(h, w, 4) uint8 of an 8-bit RGBA PNG with filter 0 rows (what core/png_writer.py writes)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    offset, idat, header = 8, b"", None
    while offset < len(data):
        length, kind = struct.unpack(">I4s", data[offset:offset + 8])
        body = data[offset + 8:offset + 8 + length]
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        offset += 12 + length
    w, h, depth, colour = header[:4]
    assert depth == 8 and colour == 6
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + 4 * w)
    assert np.all(rows[:, 0] == 0)
    return rows[:, 1:].reshape(h, w, 4)


@pytest.fixture(scope="module")
def texel_glb(addon, tmp_path_factory):
    from bake_scenes import reset_blender
    scene = reset_blender()
    uv_grid(scene, "plate", segments=2)
    uv_grid(scene, "roof", segments=1, size=1, location=(0.4, 0.3, 0.4))
    folder = tmp_path_factory.mktemp("texel_gltf")
    blend = save_blend(folder / "scene.blend")
    out = {}
    for method in ("float", "M2"):
        glb, baked = folder / f"{method}.glb", folder / f"{method}.blend"
        result = run_cli("bake", blend, "--objects", "plate", "--target", "texels", "--resolution", "16x8",
                         "--rays", "32", "--method", method, "--gltf", glb, "--save", baked)
        assert result.returncode == 0, result
        out[method] = (str(glb), str(baked))
    return out


@pytest.mark.parametrize("method, filter_", [("float", 9729), ("M2", 9728)])
def test_texel_maps_decode_to_the_gltf_frame_transfer(texel_glb, method, filter_):
    import bpy
    glb_path, blend = texel_glb[method]
    glb = Glb(glb_path)
    mesh = next(m for m in glb.json["meshes"] if m["name"] == "plate")
    extras = mesh["extras"]["shprt"]
    maps = extras["maps"]
    assert extras["target"] == "texels" and extras["frame"] == "gltf" and maps["width"] == 16
    assert extras["method"] == ("M1" if method == "float" else "M2")
    assert f"TEXCOORD_{maps['texcoord']}" in mesh["primitives"][0]["attributes"]
    images = []
    for index in maps["textures"]:
        texture = glb.json["textures"][index]
        sampler = glb.json["samplers"][texture["sampler"]]
        assert sampler["magFilter"] == sampler["minFilter"] == filter_
        image = glb.json["images"][texture["source"]]
        assert "uri" not in image and image["mimeType"] == "image/png", image
        view = glb.json["bufferViews"][image["bufferView"]]
        png = glb.bin[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]
        images.append(decode_png(png)[::-1].reshape(-1, 4))   # row 0 at v = 0
    codec = codec_from_metadata(extras)
    decoded = codec.decode(codes_from_packed_maps(images, codec.bytes_per_vertex))
    bpy.ops.wm.open_mainfile(filepath=blend)
    t, filled = texel_transfer("plate")
    expected = t.reshape(-1, 9) @ sh_rotation_matrix(BLENDER_TO_GLTF, 3).T
    steps = np.array([max(s, 1e-9) for s in extras["step"]])
    # Uniform fields: each decoded coefficient is within half a step of the glTF-frame transfer.
    error = np.abs(decoded[filled.ravel()] - expected[filled.ravel()])
    assert np.all(error <= 0.5 * steps + 1e-6), error.max(axis=0)
    assert np.all(decoded[~filled.ravel()] == codec.decode(np.zeros((1, codec.bytes_per_vertex), np.uint8)))


def test_validator_accepts_texel_map_files(texel_glb, validator, tmp_path):
    reports = validate(validator, [texel_glb["float"][0], texel_glb["M2"][0]], str(tmp_path))
    for path, report in reports.items():
        print(path, {k: report[k] for k in ("numErrors", "numWarnings", "numInfos", "numHints")})
        assert report["numErrors"] == 0, report["messages"]
        codes = {message[1] for message in report["messages"]}
        assert "DATA_URI_GLB" not in codes, report["messages"]
        print(path, sorted(codes))


def test_a_texel_bake_imported_and_exported_again_carries_no_stale_shprt_extras(scene, gltf_hooks, cli, tmp_path):
    """A texel bake's file imported (its maps are not imported) and exported again: the meshes'
    extras.shprt named texture indices the new file does not have (and shprt_texels its maps), and
    the scene's extras carried the importer's own record 'shprt_gltf_light' instead of any light."""
    import bpy
    from gltf_files import export_gltf
    uv_grid(scene, "plate", segments=2)
    world = bpy.data.worlds.new("grey")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs[0].default_value = (0.5, 0.5, 0.5, 1.0)
    scene.world = world
    blend, glb, again = tmp_path / "scene.blend", tmp_path / "texels.glb", tmp_path / "again.glb"
    save_blend(blend)
    run = cli("bake", blend, "--target", "texels", "--resolution", "8", "--rays", "16", "--method", "M2",
              "--gltf", glb)
    assert run.returncode == 0, run.stderr
    first = Glb(glb)
    assert first.mesh("plate")["extras"]["shprt"]["maps"]["textures"] and "shprt_light" in first.json["scenes"][0]["extras"]
    bpy.ops.wm.read_homefile(use_empty=True)
    assert bpy.ops.import_scene.gltf(filepath=str(glb)) == {'FINISHED'}
    assert export_gltf(again) == {'FINISHED'}
    second = Glb(again)
    assert not [k for k in second.mesh("plate").get("extras", {}) if k.startswith("shprt")], second.mesh("plate")
    assert not [k for k in second.json["scenes"][0].get("extras", {}) if k.startswith("shprt")], \
        second.json["scenes"][0]

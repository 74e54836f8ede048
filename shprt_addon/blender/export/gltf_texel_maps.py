"""glTF export of texel maps: each texel-baked mesh's maps as PNG textures bound through ``meshes[i].extras.shprt``.

glTF images are 8-bit PNG or JPEG, so the maps go as codes: a quantized bake as its own
method's codes, a float bake as M1's (8 bits per coefficient, uniform levels: the one
layout whose bytes filter, docs/NOTES-texels.md). The transfer is turned into glTF's
frame first (the same SH rotation as the vertex attributes) and encoded again there with
a codec designed on the glTF-frame texels. Image j holds bytes 4j .. 4j + 3 in R, G, B, A;
rows are flipped, since glTF's texture row 0 is the top and its v runs down (the
exporter writes v' = 1 - v). Samplers: NEAREST for every method but M1 (LINEAR allowed
there; mipmaps never, since the empty texels beyond the margin would average in), and
CLAMP_TO_EDGE. The images are PNGs in the file's binary buffer (``bufferView`` and
``mimeType``): gather_mesh_hook puts the exporter's own Texture, Sampler and Image objects
(the PNG bytes as BinaryData) in the mesh's extras, and the exporter's traversal, which
walks into extras dicts, stores each in its root list, replaces it by its index and moves
the bytes into its buffer (a .glb's BIN chunk), before the buffer is finalised.

A bake with bounces (RGB maps <object>_SHPRT_TR*, _TG*, _TB*) adds its RGB transfer as RGB
codes (core/codec/rgb_codecs.py: a packed bake's own --rgb-codec, a float bake's
DEFAULT_RGB_CODEC, each channel its own 48-bit M2 code; the vertex RGB codes' layout), designed
again from the RGB float maps on the glTF-frame texels and laid out per stream as the
direct codes are (texture j of stream S holds bytes 4j .. 4j + 3): ``extras.shprt.rgb_codes``
(RGBCodec.as_metadata, as for vertices) and ``extras.shprt.maps.rgb_textures`` ({stream:
texture indices}), NEAREST (such codes do not filter).
"""

import numpy as np

import bpy

from ...core.bands import MAX_BANDS
from ...core.codec.compression import DEFAULT_RGB_CODEC, CompressionSettings
from ...core.codec.rgb_codecs import design_rgb_codec
from ...core.png_writer import encode_png
from ...core.texels.maps import float_map_count, packed_map_bytes
from ..scene.light_store import light_rows, stored_light

NEAREST, LINEAR, CLAMP_TO_EDGE = 9728, 9729, 33071

#: The most bands a texel bake's maps carry into glTF: the maps go as 8-bit codes (a float bake as
#: M1), and the codecs store 3 bands at most (core/codec/compression.py). A vertex bake of 4 or 5
#: bands exports float attributes; glTF images have no float texel to do the same with.
GLTF_MAX_TEXEL_BANDS = 3


def target_error_bands(texels, to_gltf):
    """The most bands a target error may choose for a bake (blender/bake/target_error.py): texel maps
    going to glTF carry GLTF_MAX_TEXEL_BANDS, anything else up to MAX_BANDS (the light's)."""
    return GLTF_MAX_TEXEL_BANDS if texels and to_gltf else MAX_BANDS


def texel_gltf_refusal(bands):
    """Why a texel bake of ``bands`` cannot go into a glTF file (one line), or None when it can."""
    if int(bands) <= GLTF_MAX_TEXEL_BANDS:
        return None
    return (f"a texel bake of {int(bands)} bands cannot be exported to glTF: its maps go as 8-bit codes "
            f"(a float bake as M1), which hold {GLTF_MAX_TEXEL_BANDS} bands at most; bake texels with "
            f"--bands {GLTF_MAX_TEXEL_BANDS} or fewer, or --target vertices (float attributes carry 4 and 5 bands)")


def texel_gltf_refusals(objects):
    """One line per mesh among ``objects`` whose texel bake cannot go into a glTF file (see texel_gltf_refusal)."""
    lines, seen = [], set()
    for obj in objects:
        if obj.type != 'MESH' or obj.data.name in seen or not texel_baked(obj.data):
            continue
        seen.add(obj.data.name)
        reason = texel_gltf_refusal(obj.data["shprt_texels"]["bands"])
        if reason:
            lines.append(f"mesh '{obj.data.name}': {reason}")
    return lines


class TexelMapExport:
    """One mesh's maps in glTF's frame: ``name`` (the mesh's), ``extras`` (its extras.shprt, textures filled in at the end),
    ``pngs`` (PNG bytes per image), ``filter`` (the sampler's filter)."""

    def __init__(self, name, extras, pngs, filter_, rgb_pngs=None):
        self.name, self.extras, self.pngs, self.filter = name, extras, pngs, filter_
        self.rgb_pngs = rgb_pngs or {}           # {stream: PNG bytes per image} of the RGB codes


def texel_baked(mesh):
    """Whether a mesh holds a texel bake's record (its maps may since have been deleted: damaged_maps)."""
    metadata = mesh.get("shprt_texels")
    return hasattr(metadata, "get") and metadata.get("maps") is not None


def damaged_maps(mesh):
    """Why a texel-baked mesh's maps cannot be exported as baked (one clause), or '': a map named by its
    record (its maps, and with bounces its RGB maps, which the export reads too) is gone from
    bpy.data.images, or no longer has the bake's size (resized since)."""
    metadata = mesh["shprt_texels"]
    width, height = (int(v) for v in metadata["resolution"])
    for name in list(metadata["maps"]) + list(metadata.get("rgb_maps", ())):
        image = bpy.data.images.get(name)
        if image is None:
            return f"its texel map '{name}' is missing (deleted since the bake?)"
        if tuple(image.size) != (width, height):
            return f"its texel map '{name}' is {image.size[0]} x {image.size[1]}, not the bake's {width} x {height}"
    return ""


def has_rgb_maps(metadata, bands):
    """Whether a texel bake's RGB maps (a bake with bounces) go into the file: all present, 3 bands at
    most (the RGB codes' limit, as for vertices)."""
    names = list(metadata.get("rgb_maps", ()))
    return bool(names) and bands <= 3 and all(name in bpy.data.images for name in names)


def read_float_maps(metadata, bands):
    """((texels, bands**2) float64 Blender-frame transfer, (texels,) bool filled) from a mesh's float maps."""
    names = [n for n in metadata["maps"] if "_SHPRT_T" in n][:float_map_count(bands * bands)]
    return _read_maps(names, bands)


def read_rgb_maps(metadata, bands):
    """(texels, bands**2, 3) float64 Blender-frame RGB transfer from a mesh's RGB maps (``rgb_maps``)."""
    names = list(metadata["rgb_maps"])
    per = len(names) // 3
    return np.stack([_read_maps(names[c * per:(c + 1) * per], bands)[0] for c in range(3)], axis=2)


def _read_maps(names, bands):
    """((texels, bands**2) float64, (texels,) bool alpha > 0) from float maps ``names`` (float_map_names' layout)."""
    parts, filled = [], None
    for name in names:
        image = bpy.data.images[name]
        pixels = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        pixels = pixels.reshape(-1, 4)
        parts.append(pixels[:, :3])
        filled = pixels[:, 3] > 0 if filled is None else filled
    return np.concatenate(parts, axis=1)[:, :bands * bands].astype(np.float64), filled


def prepare_texel_maps(mesh, to_gltf_frame):
    """TexelMapExport of a texel-baked mesh; ``to_gltf_frame`` turns (n, B^2) transfer into glTF's frame."""
    metadata = mesh["shprt_texels"].to_dict()
    bands = int(metadata["bands"])
    width, height = (int(v) for v in metadata["resolution"])
    transfer, filled = read_float_maps(metadata, bands)
    codec_data = metadata.get("codec")
    method = codec_data["method"] if codec_data else "M1"
    if method.startswith("auto"):
        settings = CompressionSettings("auto", budget=int(codec_data.get("budget", 48)))
    else:
        settings = CompressionSettings(method)
    settings.check_bands(bands)
    gltf_transfer = to_gltf_frame(transfer[filled])
    light = stored_light(bpy.context.scene)
    codec = settings.design(gltf_transfer, light_rows(light, bands * bands) if light is not None else None)
    codes = np.zeros((transfer.shape[0], codec.bytes_per_vertex), dtype=np.uint8)
    codes[filled] = codec.encode(gltf_transfer)
    pngs = [encode_png(rgba.reshape(height, width, 4)[::-1]) for rgba in packed_map_bytes(codes)]
    extras = {"format": 1, "bands": bands, "frame": "gltf", "target": "texels", **codec.as_metadata()}
    extras["scale"] = extras["step"]            # the vertex extras' name for it (FORMAT.md "extras")
    uv_names = [layer.name for layer in mesh.uv_layers]
    if metadata["uv_map"] not in uv_names:
        raise ValueError(f"mesh '{mesh.name}': the UV map '{metadata['uv_map']}' its texel bake's maps are laid "
                         f"out on is gone (renamed or removed); bake it again")
    extras["maps"] = {"texcoord": uv_names.index(metadata["uv_map"]), "width": width, "height": height,
                      "textures": [], "filter": "nearest" if method != "M1" else "linear",
                      "bytes_per_texel": codec.bytes_per_vertex}
    rgb_pngs = {}
    if has_rgb_maps(metadata, bands):
        rgb = read_rgb_maps(metadata, bands)[filled]
        frame_rgb = np.stack([to_gltf_frame(np.ascontiguousarray(rgb[:, :, c])) for c in range(3)], axis=2)
        # A packed bake's own RGB codec (--rgb-codec) and method, designed again in glTF's frame; a float
        # bake's as the default codec of M2 fields.
        name = metadata.get("rgb_codec", {}).get("rgb_codec", DEFAULT_RGB_CODEC)
        rgb_codec = design_rgb_codec(frame_rgb, name, settings if codec_data else None)
        for stream, packed in rgb_codec.encode(frame_rgb).items():
            full = np.zeros((transfer.shape[0], packed.shape[1]), dtype=np.uint8)
            full[filled] = packed
            rgb_pngs[stream] = [encode_png(rgba.reshape(height, width, 4)[::-1]) for rgba in packed_map_bytes(full)]
        extras["rgb_codes"] = rgb_codec.as_metadata()
        extras["maps"]["rgb_textures"] = {stream: [] for stream in rgb_pngs}
    return TexelMapExport(mesh.name, extras, pngs, NEAREST if method != "M1" else LINEAR, rgb_pngs)


def bind_texel_maps(export):
    """Fill ``export.extras["maps"]["textures"]`` with glTF Texture objects whose images carry the PNGs as binary data.

    Called from gather_mesh_hook: the exporter's traversal of the mesh then turns each Texture
    (and its Sampler and Image) into an index and the PNG bytes into a bufferView. A mesh
    gathered again (two objects sharing it) keeps the textures it has.
    """
    from io_scene_gltf2.io.com import gltf2_io
    from io_scene_gltf2.io.exp.binary_data import BinaryData
    textures = export.extras["maps"]["textures"]
    if textures:
        return
    sampler = gltf2_io.Sampler(extensions=None, extras=None, mag_filter=export.filter, min_filter=export.filter,
                               name=f"{export.name}_SHPRT", wrap_s=CLAMP_TO_EDGE, wrap_t=CLAMP_TO_EDGE)
    for j, png in enumerate(export.pngs):
        image = gltf2_io.Image(buffer_view=BinaryData(png), extensions=None, extras=None, mime_type="image/png",
                               name=f"{export.name}_SHPRT_Q{j}", uri=None)
        textures.append(gltf2_io.Texture(extensions=None, extras=None, name=f"{export.name}_SHPRT_Q{j}",
                                         sampler=sampler, source=image))
    if export.rgb_pngs:
        nearest = gltf2_io.Sampler(extensions=None, extras=None, mag_filter=NEAREST, min_filter=NEAREST,
                                   name=f"{export.name}_SHPRT_RGB", wrap_s=CLAMP_TO_EDGE, wrap_t=CLAMP_TO_EDGE)
        for stream, pngs in export.rgb_pngs.items():
            for j, png in enumerate(pngs):
                image = gltf2_io.Image(buffer_view=BinaryData(png), extensions=None, extras=None,
                                       mime_type="image/png", name=f"{export.name}_SHPRT_Q{stream}{j}", uri=None)
                export.extras["maps"]["rgb_textures"][stream].append(
                    gltf2_io.Texture(extensions=None, extras=None, name=f"{export.name}_SHPRT_Q{stream}{j}",
                                     sampler=nearest, source=image))

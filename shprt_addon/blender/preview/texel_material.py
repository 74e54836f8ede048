"""The texel preview: PRT shading in the viewport and in Cycles from baked texel maps.

A node group "SHPRT Texel Preview" sums E = sum_k L_k T_k like "SHPRT Preview"
(material.py: the same light nodes, refreshed with it), reading T from its colour
inputs T0.. instead of attributes; each baked object gets a material "SHPRT Texel
Preview (<object>)" whose Image Texture nodes (one per float map, Linear
interpolation, Extend at the borders, on the bake's UV map) feed the group, so the
viewport and a Cycles render show the maps. The float maps filter correctly.

Decoded and Difference modes (the scene's ``preview_mode``, as the vertex preview's):
a packed bake's code maps (<object>_SHPRT_Q..) are decoded when its preview material
is made, into float images <object>_SHPRT_D0.. (the codec's own numpy decode, the
one the vertex path's SHPRT_D attributes and the viewer's tests are held to), which
the material samples with Closest interpolation: each fragment shows its nearest
texel's decoded code, as the viewer's texelFetch of the code maps does. Decoding in
shader nodes instead would be a second decoder to keep in step with every codec (bit
fields across bytes, Lloyd-Max tables, the automatic widths); decoding at preview
time rather than at bake time keeps those maps (16 bytes per texel each) out of the
bake's memory and out of the .blend until a preview asks. Difference shows
|E_decoded - E_float| x 10 with the float maps sampled as in Float mode (Linear): what
using the code maps instead of the float maps costs, the codec's error plus the
nearest fetch.

RGB maps (a bake with bounces: <object>_SHPRT_TR*, _TG*, _TB*) feed the group's TR0.., TG0..,
TB0.. inputs through Image Textures like the float maps' (Linear, Extend): the float shading is
then E_c = sum_k L_k,c T_k,c of each channel's own total transfer, told apart from a bake
without them as the vertex preview does (material.py: T_0 of the three channels, 0 when
unlinked).
"""

import bpy

from ...core.codec.compression import codec_from_metadata
from ...core.codec.rgb_codecs import rgb_codec_from_metadata
from ...core.texels.maps import decoded_float_maps, decoded_map_names, decoded_rgb_float_maps, rgb_decoded_map_names
from ..scene.attributes import transfer_attribute_names
from ..scene.materials import PREVIEW_MATERIAL_TAG, TEXEL_PREVIEW_PREFIX
from ..scene.texel_images import TexelMap, read_code_bytes, write_texel_images
from .material import (PREVIEW_BANDS, _irradiance_sum, _rgb_irradiance_sum, light_nodes,
                       emit_group_colour, new_shading_group, set_preview_mode, shade_rgb_or_direct,
                       write_light_nodes)

TEXEL_GROUP_NAME = "SHPRT Texel Preview"
TEXEL_MATERIAL_PREFIX = TEXEL_PREVIEW_PREFIX         # the material of object X is "SHPRT Texel Preview (X)"
MAP_INPUTS = [f"T{j}" for j in range(len(transfer_attribute_names(PREVIEW_BANDS)))]
#: The decoded maps' inputs (Decoded and Difference modes).
DECODED_INPUTS = [f"D{j}" for j in range(len(MAP_INPUTS))]
#: The RGB maps' inputs (a bake with bounces), per channel R, G, B.
RGB_INPUTS = [[f"T{c}{j}" for j in range(len(MAP_INPUTS))] for c in "RGB"]
#: The RGB codes' decoded maps' inputs (a packed bake with bounces), per channel R, G, B.
DECODED_RGB_INPUTS = [[f"D{c}{j}" for j in range(len(MAP_INPUTS))] for c in "RGB"]
#: Marks a group with the decoded and RGB inputs and the mode nodes; an older group is rebuilt in place.
TEXEL_GROUP_VERSION_NODE = "SHPRT Texel Version 4"


def ensure_texel_group():
    """The group (made on first use): Base Color, T0.. and D0.. in; Color (E / pi * base) and Irradiance out,
    by the preview mode (material.shade_rgb_or_direct, material.shade_by_mode)."""
    group = bpy.data.node_groups.get(TEXEL_GROUP_NAME)
    if group is not None and TEXEL_GROUP_VERSION_NODE in group.nodes:
        return group
    if group is None:
        group = new_shading_group(TEXEL_GROUP_NAME)
    for name in MAP_INPUTS + DECODED_INPUTS + [n for inputs in (RGB_INPUTS, DECODED_RGB_INPUTS)
                                               for channel in inputs for n in channel]:
        if name not in group.interface.items_tree:
            socket = group.interface.new_socket(name, in_out='INPUT', socket_type='NodeSocketColor')
            socket.default_value = (0.0, 0.0, 0.0, 1.0)
    group.nodes.clear()
    nodes = group.nodes
    marker = nodes.new('NodeFrame')
    marker.name = marker.label = TEXEL_GROUP_VERSION_NODE
    inputs = nodes.new('NodeGroupInput')
    lights = light_nodes(nodes)
    floated = _irradiance_sum(group, None, lights, -1200, 0, colours=[inputs.outputs[n] for n in MAP_INPUTS])
    decoded = _irradiance_sum(group, None, lights, -1200, -75 * PREVIEW_BANDS ** 2 - 400,
                              colours=[inputs.outputs[n] for n in DECODED_INPUTS])
    # The float shading: the RGB maps' where the bake has them, else the float maps'.
    rgb, has_rgb = _rgb_irradiance_sum(group, lights, -1200, -150 * PREVIEW_BANDS ** 2 - 800,
                                       colours=[[inputs.outputs[n] for n in channel] for channel in RGB_INPUTS])
    # The decoded shading: the RGB codes' decode where the bake has it, else the direct codes'; and the float
    # it is compared with in the Difference mode: the RGB maps beside RGB codes (as the vertex group).
    decoded_rgb, has_decoded_rgb = _rgb_irradiance_sum(
        group, lights, -1200, -225 * PREVIEW_BANDS ** 2 - 1200,
        colours=[[inputs.outputs[n] for n in channel] for channel in DECODED_RGB_INPUTS])
    shade_rgb_or_direct(group, inputs, (floated, rgb, has_rgb), (decoded, decoded_rgb, has_decoded_rgb))
    from ..scene.light_store import stored_light
    light = stored_light(bpy.context.scene)
    if light is not None:
        write_light_nodes(group, light)
    settings = getattr(bpy.context.scene, "shprt", None)
    if settings is not None:
        set_preview_mode(settings.preview_mode)
    return group


def decoded_texel_maps(obj, metadata):
    """The names of obj's decoded maps <object>_SHPRT_D0.., made (again) from its code maps and the
    codec in ``metadata`` (the mesh's shprt_texels); [] for a float bake. ValueError naming the
    object when a code map is missing or has another size."""
    if "codec" not in metadata:
        return []
    codec = codec_from_metadata(metadata["codec"])
    coefficients = len(codec.bits)
    code_maps = [m for m in metadata["maps"] if "_SHPRT_Q" in m]
    width, height = (int(v) for v in metadata["resolution"])
    try:
        packed = read_code_bytes(code_maps, width, height, codec.bytes_per_vertex)
    except ValueError as error:
        raise ValueError(f"object '{obj.name}': {error}; bake it again") from None
    maps = decoded_float_maps(packed, codec, coefficients)
    del packed
    names = decoded_map_names(obj.name, coefficients)
    write_texel_images([TexelMap(name, pixels, width, height) for name, pixels in zip(names, maps)])
    return names


def decoded_rgb_texel_maps(obj, metadata):
    """The names of obj's decoded RGB maps <object>_SHPRT_DR0.., _DG0.., _DB0.. (R's, then G's, then B's),
    made (again) from its RGB code maps and ``rgb_codec``; [] for a bake without RGB codes. ValueError
    naming the object when a code map is missing or has another size."""
    if "rgb_codec" not in metadata or "rgb_code_maps" not in metadata:
        return []
    data = metadata["rgb_codec"]
    codec = rgb_codec_from_metadata(data.to_dict() if hasattr(data, "to_dict") else data)
    coefficients = len(next(iter(codec.codecs.values())).bits)
    width, height = (int(v) for v in metadata["resolution"])
    try:
        streams = {stream: read_code_bytes(list(metadata["rgb_code_maps"][stream]), width, height,
                                           codec.stream_bytes(stream)) for stream in codec.codecs}
    except (KeyError, ValueError) as error:
        raise ValueError(f"object '{obj.name}': {error}; bake it again") from None
    maps = decoded_rgb_float_maps(streams, codec, coefficients)
    del streams
    names = rgb_decoded_map_names(obj.name, coefficients)
    write_texel_images([TexelMap(name, pixels, width, height) for channel_names, channel in zip(names, maps)
                        for name, pixels in zip(channel_names, channel)])
    return [name for channel_names in names for name in channel_names]


def texel_preview_material(obj, need_decoded=False):
    """The object's texel preview material, (re)built from its mesh's ``shprt_texels`` metadata.

    A packed bake's code maps are decoded for the Decoded and Difference modes; when they cannot
    be (a code map removed or replaced), the material shows the float maps and the decoded
    inputs stay 0, unless ``need_decoded`` (render-preview --mode decoded|difference): then the
    ValueError naming the object and the map."""
    metadata = obj.data.get("shprt_texels")
    if metadata is None:
        raise ValueError(f"object '{obj.name}' has no texel bake (no shprt_texels metadata)")
    name = f"{TEXEL_MATERIAL_PREFIX} ({obj.name})"
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.use_nodes = True
    material[PREVIEW_MATERIAL_TAG] = True            # the bounces read the mesh's own material under it
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    group = nodes.new('ShaderNodeGroup')
    group.node_tree = ensure_texel_group()
    uv = nodes.new('ShaderNodeUVMap')
    uv.uv_map = metadata["uv_map"]
    uv.location = (-700, 0)
    float_maps = [m for m in metadata["maps"] if "_SHPRT_T" in m]
    rgb_maps = list(metadata.get("rgb_maps", ()))
    try:
        decoded_maps = decoded_texel_maps(obj, metadata)
        decoded_rgb_maps = decoded_rgb_texel_maps(obj, metadata)
    except ValueError:
        if need_decoded:
            raise
        decoded_maps = decoded_rgb_maps = []
    for column, (names, sockets, interpolation) in enumerate(((float_maps, MAP_INPUTS, 'Linear'),
                                                              (decoded_maps, DECODED_INPUTS, 'Closest'))):
        for j, image_name in enumerate(names):
            texture = nodes.new('ShaderNodeTexImage')
            texture.image = bpy.data.images.get(image_name)
            texture.interpolation = interpolation
            texture.extension = 'EXTEND'
            texture.location = (-450 - 300 * column, -280 * j)
            links.new(uv.outputs["UV"], texture.inputs["Vector"])
            links.new(texture.outputs["Color"], group.inputs[sockets[j]])
    for j, (image_name, interpolation) in enumerate([(n, 'Linear') for n in rgb_maps] +
                                                    [(n, 'Closest') for n in decoded_rgb_maps]):
        texture = nodes.new('ShaderNodeTexImage')
        texture.image = bpy.data.images.get(image_name)
        texture.interpolation = interpolation
        texture.extension = 'EXTEND'
        texture.location = (-1050, -280 * j)
        links.new(uv.outputs["UV"], texture.inputs["Vector"])
        links.new(texture.outputs["Color"], group.inputs[image_name.rsplit("_SHPRT_", 1)[1]])
    emit_group_colour(nodes, links, group, x=-100)
    return material


def assign_texel_preview(obj):
    """Show obj's texel bake: its texel preview material in every slot, linked to the object
    (slot.link = 'OBJECT'), so the mesh's own materials stay; one slot is made when it has none."""
    material = texel_preview_material(obj)
    if not obj.material_slots:
        obj.data.materials.append(material)
        return material
    for slot in obj.material_slots:
        slot.link = 'OBJECT'
        slot.material = material
    return material

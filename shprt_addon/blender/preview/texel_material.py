"""The texel preview: PRT shading in the viewport and in Cycles from baked texel maps.

A node group "SHPRT Texel Preview" sums E = sum_k L_k T_k like "SHPRT Preview"
(material.py: the same light nodes, refreshed with it), reading T from its colour
inputs T0.. instead of attributes; each baked object gets a material "SHPRT Texel
Preview (<object>)" whose Image Texture nodes (one per float map, Linear
interpolation, Extend at the borders, on the bake's UV map) feed the group, so the
viewport and a Cycles render show the maps. The float maps filter correctly;
packed-code maps (<object>_SHPRT_Q..) are not decoded here: sampled they must be
Closest (no filtering), and their decode is the glTF viewer's job.
"""

import math

import bpy

from ..scene.attributes import transfer_attribute_names
from .material import (DEFAULT_BASE, PREVIEW_BANDS, _irradiance_sum, _vector_math, light_nodes,
                       emit_group_colour, write_light_nodes)

TEXEL_GROUP_NAME = "SHPRT Texel Preview"
TEXEL_MATERIAL_PREFIX = "SHPRT Texel Preview"
MAP_INPUTS = [f"T{j}" for j in range(len(transfer_attribute_names(PREVIEW_BANDS)))]


def ensure_texel_group():
    """The group (made on first use): Base Color and T0.. in; Color (E / pi * base) and Irradiance out."""
    group = bpy.data.node_groups.get(TEXEL_GROUP_NAME)
    if group is not None:
        return group
    group = bpy.data.node_groups.new(TEXEL_GROUP_NAME, 'ShaderNodeTree')
    group.interface.new_socket("Base Color", in_out='INPUT', socket_type='NodeSocketColor')
    for name in MAP_INPUTS:
        socket = group.interface.new_socket(name, in_out='INPUT', socket_type='NodeSocketColor')
        socket.default_value = (0.0, 0.0, 0.0, 1.0)
    group.interface.new_socket("Color", in_out='OUTPUT', socket_type='NodeSocketColor')
    group.interface.new_socket("Irradiance", in_out='OUTPUT', socket_type='NodeSocketColor')
    group.interface.items_tree["Base Color"].default_value = (*DEFAULT_BASE, 1.0)
    nodes, links = group.nodes, group.links
    inputs, outputs = nodes.new('NodeGroupInput'), nodes.new('NodeGroupOutput')
    lights = light_nodes(nodes)
    total = _irradiance_sum(group, None, lights, -1200, 0, colours=[inputs.outputs[n] for n in MAP_INPUTS])
    over_pi = _vector_math(nodes, 'SCALE', 400, 0)
    over_pi.inputs["Scale"].default_value = 1.0 / math.pi
    links.new(total.outputs["Vector"], over_pi.inputs[0])
    shaded = _vector_math(nodes, 'MULTIPLY', 600, 0)
    links.new(over_pi.outputs["Vector"], shaded.inputs[0])
    links.new(inputs.outputs["Base Color"], shaded.inputs[1])
    links.new(shaded.outputs["Vector"], outputs.inputs["Color"])
    links.new(total.outputs["Vector"], outputs.inputs["Irradiance"])
    inputs.location, outputs.location = (-1700, 300), (800, 0)
    from ..scene.light_store import stored_light
    light = stored_light(bpy.context.scene)
    if light is not None:
        write_light_nodes(group, light)
    return group


def texel_preview_material(obj):
    """The object's texel preview material, (re)built from its mesh's ``shprt_texels`` metadata."""
    metadata = obj.data.get("shprt_texels")
    if metadata is None:
        raise ValueError(f"object '{obj.name}' has no texel bake (no shprt_texels metadata)")
    name = f"{TEXEL_MATERIAL_PREFIX} ({obj.name})"
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.use_nodes = True
    nodes, links = material.node_tree.nodes, material.node_tree.links
    nodes.clear()
    group = nodes.new('ShaderNodeGroup')
    group.node_tree = ensure_texel_group()
    uv = nodes.new('ShaderNodeUVMap')
    uv.uv_map = metadata["uv_map"]
    uv.location = (-700, 0)
    float_maps = [m for m in metadata["maps"] if "_SHPRT_T" in m]
    for j, image_name in enumerate(float_maps):
        texture = nodes.new('ShaderNodeTexImage')
        texture.image = bpy.data.images.get(image_name)
        texture.interpolation = 'Linear'
        texture.extension = 'EXTEND'
        texture.location = (-450, -280 * j)
        links.new(uv.outputs["UV"], texture.inputs["Vector"])
        links.new(texture.outputs["Color"], group.inputs[MAP_INPUTS[j]])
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

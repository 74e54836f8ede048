"""The "SHPRT Preview" node group: PRT shading in the viewport from the baked attributes.

E = sum_k L_k T_k (interface.md), and the preview shows E / pi times the base
colour, which is what a diffuse surface under the light would reflect. The light's
coefficients are values inside the group ("SHPRT L0" ...), refreshed by
:func:`update_preview_light` whenever the light is projected again; the transfer
comes from the mesh's SHPRT_T* attributes through Attribute nodes, so the same group
serves every baked mesh.
"""

import math

import bpy

from .bake_attributes import transfer_attribute_names

GROUP_NAME = "SHPRT Preview"
MATERIAL_NAME = "SHPRT Preview"
PREVIEW_BANDS = 3


def _light_node_name(k):
    return f"SHPRT L{k}"


def ensure_preview_group():
    """The node group (created on first use): Base Color in; Color (E/pi * base) and Irradiance out."""
    group = bpy.data.node_groups.get(GROUP_NAME)
    if group is not None:
        return group
    group = bpy.data.node_groups.new(GROUP_NAME, 'ShaderNodeTree')
    group.interface.new_socket("Base Color", in_out='INPUT', socket_type='NodeSocketColor')
    group.interface.new_socket("Color", in_out='OUTPUT', socket_type='NodeSocketColor')
    group.interface.new_socket("Irradiance", in_out='OUTPUT', socket_type='NodeSocketColor')
    group.interface.items_tree["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    nodes, links = group.nodes, group.links
    inputs = nodes.new('NodeGroupInput')
    outputs = nodes.new('NodeGroupOutput')
    total = None
    for j, name in enumerate(transfer_attribute_names(PREVIEW_BANDS)):
        attribute = nodes.new('ShaderNodeAttribute')
        attribute.attribute_type = 'GEOMETRY'
        attribute.attribute_name = name
        attribute.location = (-900, -220 * j)
        separate = nodes.new('ShaderNodeSeparateColor')
        separate.location = (-700, -220 * j)
        links.new(attribute.outputs["Color"], separate.inputs["Color"])
        for c in range(3):
            k = 3 * j + c
            light = nodes.new('ShaderNodeCombineXYZ')
            light.name = light.label = _light_node_name(k)
            light.location = (-500, -75 * k)
            scaled = nodes.new('ShaderNodeVectorMath')
            scaled.operation = 'SCALE'
            scaled.location = (-300, -75 * k)
            links.new(light.outputs["Vector"], scaled.inputs[0])
            links.new(separate.outputs[c], scaled.inputs["Scale"])
            if total is None:
                total = scaled
            else:
                add = nodes.new('ShaderNodeVectorMath')
                add.operation = 'ADD'
                add.location = (-100, -75 * k)
                links.new(total.outputs["Vector"], add.inputs[0])
                links.new(scaled.outputs["Vector"], add.inputs[1])
                total = add
    over_pi = nodes.new('ShaderNodeVectorMath')
    over_pi.operation = 'SCALE'
    over_pi.inputs["Scale"].default_value = 1.0 / math.pi
    links.new(total.outputs["Vector"], over_pi.inputs[0])
    shaded = nodes.new('ShaderNodeVectorMath')
    shaded.operation = 'MULTIPLY'
    links.new(over_pi.outputs["Vector"], shaded.inputs[0])
    links.new(inputs.outputs["Base Color"], shaded.inputs[1])
    links.new(shaded.outputs["Vector"], outputs.inputs["Color"])
    links.new(total.outputs["Vector"], outputs.inputs["Irradiance"])
    inputs.location, outputs.location = (-1100, 0), (500, 0)
    return group


def update_preview_light(coefficients):
    """Write (>= 9, 3) light coefficients into the group's light nodes (extra bands are ignored)."""
    group = ensure_preview_group()
    for k in range(PREVIEW_BANDS * PREVIEW_BANDS):
        node = group.nodes[_light_node_name(k)]
        value = coefficients[k] if k < len(coefficients) else (0.0, 0.0, 0.0)
        for c in range(3):
            node.inputs[c].default_value = float(value[c])


def preview_material(base_color=(0.8, 0.8, 0.8)):
    """A material that emits the PRT shading (so any render engine shows exactly E/pi * base)."""
    material = bpy.data.materials.get(MATERIAL_NAME)
    if material is None:
        material = bpy.data.materials.new(MATERIAL_NAME)
        material.use_nodes = True
        nodes, links = material.node_tree.nodes, material.node_tree.links
        nodes.clear()
        group = nodes.new('ShaderNodeGroup')
        group.node_tree = ensure_preview_group()
        group.inputs["Base Color"].default_value = (*base_color, 1.0)
        emission = nodes.new('ShaderNodeEmission')
        output = nodes.new('ShaderNodeOutputMaterial')
        links.new(group.outputs["Color"], emission.inputs["Color"])
        links.new(emission.outputs["Emission"], output.inputs["Surface"])
        group.location, emission.location, output.location = (-300, 0), (0, 0), (250, 0)
    return material

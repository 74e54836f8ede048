"""The "SHPRT Preview" node group: PRT shading in the viewport from the baked attributes.

E = sum_k L_k T_k (docs/INTERFACE.md), and the preview shows E / pi times the base
colour, which is what a diffuse surface under the light reflects. The light's
coefficients are values inside the group ("SHPRT L0" ...; an object baked with its own
light centre adds its offset from them, Object attributes on its mesh), refreshed by
:func:`update_preview_light` whenever the light is projected again (preview_live.py
does it when the world changes or rotates); the transfer comes from the mesh's
SHPRT_T* attributes through Attribute nodes, so one group serves every baked mesh.

The group also reads SHPRT_D* (the decoded transfer of a quantized method) and
shows, by the scene's ``preview_mode``: the float shading, the decoded shading, or
|decoded - float| x 10, so a user sees what a method costs.

It sums every band the add-on bakes (up to MAX_BANDS: 25 coefficients, SHPRT_T0..T8),
so a 5-band bake is shown with all 5; a mesh with fewer bands has no attributes for
the rest, which Attribute nodes read as 0. Each sum is clamped at 0 per channel
before it is shown, as the shaders do: a ringing light can make a shadowed point's
irradiance negative, and a negative channel is never a colour (the bake report's
``negative_irradiance_share`` counts such points). A group saved by an older version
(3 bands, no clamp; or without RGB) is rebuilt in place, so materials that use it keep working.

A mesh baked with bounces (issue 14) has the RGB transfer SHPRT_TR*, SHPRT_TG*, SHPRT_TB*:
its float shading is then E_c = sum_k L_k,c T_k,c with each channel's own transfer (the
direct light and every bounce). The group tells the two apart by T_0 of the three channels
(the R of SHPRT_TR0, SHPRT_TG0, SHPRT_TB0): a missing attribute reads 0, and a baked T_0 is
never negative and is 0 only where no light arrives in that channel at all, where both
sums are 0 (Cycles reads a missing attribute's alpha as 1, so alpha cannot tell). With a packed
method such a mesh also has the RGB codes' decoded transfer SHPRT_DR*, SHPRT_DG*, SHPRT_DB*
(core/codec/rgb_codecs.py), told apart the same way: the Decoded mode then shows E_c of the
decoded RGB transfer and the Difference mode |decoded RGB - float RGB| x 10; a mesh without
them shows the direct transfer's SHPRT_D* against SHPRT_T*, as before.
"""

import math

import bpy

from ...core.bands import MAX_BANDS
from ..scene.attributes import transfer_attribute_names
from ..scene.materials import PREVIEW_MATERIAL_TAG, is_texel_preview

GROUP_NAME = "SHPRT Preview"
MATERIAL_NAME = "SHPRT Preview"
#: Bands the group sums: every band a bake can have.
PREVIEW_BANDS = MAX_BANDS
#: Marks a group built by this version (all bands, clamped, RGB transfer, per-object light offsets,
#: decoded RGB); older groups are rebuilt.
GROUP_VERSION_NODE = "SHPRT Version 5"
DIFFERENCE_GAIN = 10.0
MODE_NODES = {"DECODED": "SHPRT Show Decoded", "DIFFERENCE": "SHPRT Show Difference"}


def _light_node_name(k):
    return f"SHPRT L{k}"


def _vector_math(nodes, operation, x, y):
    node = nodes.new('ShaderNodeVectorMath')
    node.operation = operation
    node.location = (x, y)
    return node


def _add_term(nodes, links, total, term, x, y):
    """The running sum's node after adding ``term`` (a Vector Math node) to ``total`` (None at first)."""
    if total is None:
        return term
    add = _vector_math(nodes, 'ADD', x, y)
    links.new(total.outputs["Vector"], add.inputs[0])
    links.new(term.outputs["Vector"], add.inputs[1])
    return add


def _clamped_at_zero(nodes, links, total, x, y):
    """max(total, 0) per channel: no negative irradiance is shown as a colour."""
    clamped = _vector_math(nodes, 'MAXIMUM', x, y)
    clamped.inputs[1].default_value = (0.0, 0.0, 0.0)
    links.new(total.outputs["Vector"], clamped.inputs[0])
    return clamped


def light_nodes(nodes):
    """Per coefficient k, the node whose Vector is the light L_k (RGB) an object is shaded with: the
    scene's (a Combine XYZ named for write_light_nodes) plus the object's own offset, an Object
    attribute ``shprt_light_offset_L<k>`` (scene/object_lights.py: --light-centre object), which
    Blender looks up on the object, then its mesh, and reads as 0 when neither has it."""
    from ..scene.object_lights import offset_name
    links = nodes.id_data.links
    lights = []
    for k in range(PREVIEW_BANDS * PREVIEW_BANDS):
        light = nodes.new('ShaderNodeCombineXYZ')
        light.name = light.label = _light_node_name(k)
        light.location = (-1800, -75 * k)
        offset = nodes.new('ShaderNodeAttribute')
        offset.attribute_type = 'OBJECT'
        offset.attribute_name = offset_name(k)
        offset.location = (-1800, -75 * k - 30)
        own = _vector_math(nodes, 'ADD', -1600, -75 * k)
        links.new(light.outputs["Vector"], own.inputs[0])
        links.new(offset.outputs["Vector"], own.inputs[1])
        lights.append(own)
    return lights


def _irradiance_sum(group, prefix, lights, x, y, colours=None):
    """Nodes summing L_k * T_k over the coefficients of attributes ``prefix``0..; returns the node of
    max(sum, 0) per channel. ``colours``: sockets to read T0.. from instead (the texel preview's maps)."""
    nodes, links = group.nodes, group.links
    total = None
    for j, name in enumerate(transfer_attribute_names(PREVIEW_BANDS)):
        if colours is None:
            attribute = nodes.new('ShaderNodeAttribute')
            attribute.attribute_type = 'GEOMETRY'
            attribute.attribute_name = prefix + name[len("SHPRT_T"):]
            attribute.location = (x, y - 220 * j)
            colour = attribute.outputs["Color"]
        else:
            colour = colours[j]
        separate = nodes.new('ShaderNodeSeparateColor')
        separate.location = (x + 200, y - 220 * j)
        links.new(colour, separate.inputs["Color"])
        for c in range(3):
            k = 3 * j + c
            if k >= len(lights):
                break                          # the last attribute's unused channels
            scaled = _vector_math(nodes, 'SCALE', x + 600, y - 75 * k)
            links.new(lights[k].outputs["Vector"], scaled.inputs[0])
            links.new(separate.outputs[c], scaled.inputs["Scale"])
            total = _add_term(nodes, links, total, scaled, x + 800, y - 75 * k)
    return _clamped_at_zero(nodes, links, total, x + 1000, y)


def _rgb_irradiance_sum(group, lights, x, y, prefixes=("SHPRT_TR", "SHPRT_TG", "SHPRT_TB"), colours=None):
    """Nodes summing L_k,c * T_k,c per channel over SHPRT_TR*, SHPRT_TG*, SHPRT_TB* (or ``prefixes``:
    SHPRT_DR.., the decoded RGB codes); returns (node of max(sum, 0), a Math node whose Value is 1
    where the mesh has them, else 0). ``colours``: per channel R, G, B a list of sockets to read
    TR0.. from instead (the texel preview's RGB maps; an unlinked socket reads 0 as a missing
    attribute does)."""
    nodes, links = group.nodes, group.links
    total, dc = None, []
    for j, name in enumerate(transfer_attribute_names(PREVIEW_BANDS)):
        separated = []
        for p, prefix in enumerate(prefixes):
            if colours is None:
                attribute = nodes.new('ShaderNodeAttribute')
                attribute.attribute_type = 'GEOMETRY'
                attribute.attribute_name = prefix + name[len("SHPRT_T"):]
                attribute.location = (x, y - 660 * j - 220 * p)
                colour = attribute.outputs["Color"]
            else:
                colour = colours[p][j]
            separate = nodes.new('ShaderNodeSeparateColor')
            separate.location = (x + 200, y - 660 * j - 220 * p)
            links.new(colour, separate.inputs["Color"])
            separated.append(separate)
            if j == 0:
                dc.append(separate.outputs[0])
        for c in range(3):
            k = 3 * j + c
            if k >= len(lights):
                break
            # (T_k,R, T_k,G, T_k,B) * L_k, channel by channel.
            combine = nodes.new('ShaderNodeCombineXYZ')
            combine.location = (x + 400, y - 75 * k)
            for p in range(3):
                links.new(separated[p].outputs[c], combine.inputs[p])
            product = _vector_math(nodes, 'MULTIPLY', x + 600, y - 75 * k)
            links.new(lights[k].outputs["Vector"], product.inputs[0])
            links.new(combine.outputs["Vector"], product.inputs[1])
            total = _add_term(nodes, links, total, product, x + 800, y - 75 * k)
    clamped = _clamped_at_zero(nodes, links, total, x + 1000, y)
    largest = dc[0]
    for other in dc[1:]:
        biggest = nodes.new('ShaderNodeMath')
        biggest.operation = 'MAXIMUM'
        links.new(largest, biggest.inputs[0])
        links.new(other, biggest.inputs[1])
        largest = biggest.outputs[0]
    present = nodes.new('ShaderNodeMath')
    present.operation = 'GREATER_THAN'
    present.inputs[1].default_value = 0.0
    links.new(largest, present.inputs[0])
    return clamped, present


def ensure_preview_group():
    """The node group (created on first use): Base Color in; Color (E/pi * base) and Irradiance out."""
    group = bpy.data.node_groups.get(GROUP_NAME)
    if group is not None and GROUP_VERSION_NODE in group.nodes:
        return group
    group = group or new_shading_group(GROUP_NAME)
    _build_group(group)
    settings = getattr(bpy.context.scene, "shprt", None)
    if settings is not None:
        set_preview_mode(settings.preview_mode)
    return group


def new_shading_group(name):
    """A new shader node group with the sockets every preview group has: Base Color (DEFAULT_BASE) in,
    Color and Irradiance out (the vertex and the texel groups add their own inputs)."""
    group = bpy.data.node_groups.new(name, 'ShaderNodeTree')
    group.interface.new_socket("Base Color", in_out='INPUT', socket_type='NodeSocketColor')
    group.interface.new_socket("Color", in_out='OUTPUT', socket_type='NodeSocketColor')
    group.interface.new_socket("Irradiance", in_out='OUTPUT', socket_type='NodeSocketColor')
    group.interface.items_tree["Base Color"].default_value = (*DEFAULT_BASE, 1.0)
    return group


def _build_group(group):
    """(Re)build the group's nodes; its sockets, and the materials that use it, stay."""
    group.nodes.clear()
    nodes = group.nodes
    marker = nodes.new('NodeFrame')
    marker.name = marker.label = GROUP_VERSION_NODE
    inputs = nodes.new('NodeGroupInput')
    lights = light_nodes(nodes)
    floated = _irradiance_sum(group, "SHPRT_T", lights, -1200, 0)
    decoded = _irradiance_sum(group, "SHPRT_D", lights, -1200, -75 * PREVIEW_BANDS ** 2 - 400)
    # The float shading: the RGB transfer's where the mesh has it, else SHPRT_T*'s.
    rgb, has_rgb = _rgb_irradiance_sum(group, lights, -1200, -150 * PREVIEW_BANDS ** 2 - 800)
    # The decoded shading: the RGB codes' decoded transfer where the mesh has it, else SHPRT_D*'s;
    # and the float it is compared with in the Difference mode: the RGB float beside RGB codes.
    decoded_rgb, has_decoded_rgb = _rgb_irradiance_sum(group, lights, -1200, -225 * PREVIEW_BANDS ** 2 - 1200,
                                                       ("SHPRT_DR", "SHPRT_DG", "SHPRT_DB"))
    shade_rgb_or_direct(group, inputs, (floated, rgb, has_rgb), (decoded, decoded_rgb, has_decoded_rgb))


def vector_switch(group, factor, when_0, when_1):
    """A Mix (Vector) node's result socket: ``when_0`` where the ``factor`` socket is 0, ``when_1`` where 1."""
    mix = group.nodes.new('ShaderNodeMix')
    mix.data_type = 'VECTOR'
    group.links.new(factor, mix.inputs[0])
    group.links.new(when_0, mix.inputs[4])
    group.links.new(when_1, mix.inputs[5])
    return mix.outputs[1]


def shade_rgb_or_direct(group, inputs, floated, decoded):
    """The vertex and texel groups' shading from their sums: ``floated`` and ``decoded`` are each
    (direct sum, RGB sum, has-RGB node) of _irradiance_sum and _rgb_irradiance_sum. The float shading
    is the RGB sum where the bake has RGB transfer, else the direct one; the decoded likewise; the
    Difference mode compares the decoded RGB with the float RGB, else the decoded with the float
    direct transfer; then shade_by_mode."""
    (direct, rgb, has_rgb), (decoded_direct, decoded_rgb, has_decoded_rgb) = floated, decoded
    float_shading = vector_switch(group, has_rgb.outputs[0], direct.outputs["Vector"], rgb.outputs["Vector"])
    decoded_shading = vector_switch(group, has_decoded_rgb.outputs[0], decoded_direct.outputs["Vector"],
                                    decoded_rgb.outputs["Vector"])
    compared = vector_switch(group, has_decoded_rgb.outputs[0], direct.outputs["Vector"], rgb.outputs["Vector"])
    shade_by_mode(group, inputs, float_shading, compared, decoded_shading)


def shade_by_mode(group, inputs, float_shading, compared, decoded_shading):
    """The group's outputs by the preview mode: ``float_shading``, ``decoded_shading``, or
    |decoded_shading - compared| x DIFFERENCE_GAIN (all three Vector sockets: E of the float
    transfer shown, of the decoded one, and the float E the decoded one is compared with), each as
    Color (E / pi x Base Color) and Irradiance. The mode is two Value nodes (MODE_NODES) that
    set_preview_mode sets; the vertex and the texel groups share this tail."""
    nodes, links = group.nodes, group.links
    outputs = nodes.new('NodeGroupOutput')
    shown = {}
    for name in MODE_NODES.values():
        value = nodes.new('ShaderNodeValue')
        value.name = value.label = name
        value.outputs[0].default_value = 0.0
        shown[name] = value
    # mix(E_float, E_decoded, show_decoded), then mix with |E_d - E_f| * gain by show_difference.
    pick = vector_switch(group, shown[MODE_NODES["DECODED"]].outputs[0], float_shading, decoded_shading)
    difference = _vector_math(nodes, 'SUBTRACT', -100, -400)
    links.new(decoded_shading, difference.inputs[0])
    links.new(compared, difference.inputs[1])
    magnitude = _vector_math(nodes, 'ABSOLUTE', 50, -400)
    links.new(difference.outputs["Vector"], magnitude.inputs[0])
    gained = _vector_math(nodes, 'SCALE', 200, -400)
    gained.inputs["Scale"].default_value = DIFFERENCE_GAIN
    links.new(magnitude.outputs["Vector"], gained.inputs[0])
    choose = vector_switch(group, shown[MODE_NODES["DIFFERENCE"]].outputs[0], pick, gained.outputs["Vector"])
    over_pi = _vector_math(nodes, 'SCALE', 400, 0)
    over_pi.inputs["Scale"].default_value = 1.0 / math.pi
    links.new(choose, over_pi.inputs[0])
    shaded = _vector_math(nodes, 'MULTIPLY', 600, 0)
    links.new(over_pi.outputs["Vector"], shaded.inputs[0])
    links.new(inputs.outputs["Base Color"], shaded.inputs[1])
    links.new(shaded.outputs["Vector"], outputs.inputs["Color"])
    links.new(choose, outputs.inputs["Irradiance"])
    inputs.location, outputs.location = (-1700, 300), (800, 0)


def update_preview_light(coefficients):
    """Write (bands**2, 3) light coefficients into the group's light nodes (missing bands are 0),
    and into the texel preview's group when there is one (texel_material.py)."""
    write_light_nodes(ensure_preview_group(), coefficients)
    from .texel_material import TEXEL_GROUP_NAME
    texel_group = bpy.data.node_groups.get(TEXEL_GROUP_NAME)
    if texel_group is not None:
        write_light_nodes(texel_group, coefficients)


def write_light_nodes(group, coefficients):
    """The light nodes ("SHPRT L0" ..) of a preview group set to (bands**2, 3) coefficients (missing: 0)."""
    for k in range(PREVIEW_BANDS * PREVIEW_BANDS):
        node = group.nodes[_light_node_name(k)]
        value = coefficients[k] if k < len(coefficients) else (0.0, 0.0, 0.0)
        for c in range(3):
            node.inputs[c].default_value = float(value[c])


def set_preview_mode(mode):
    """'FLOAT', 'DECODED' or 'DIFFERENCE' (the scene setting's values), in the vertex preview's
    group and in the texel preview's (texel_material.py) where they exist."""
    from .texel_material import TEXEL_GROUP_NAME
    for group_name in (GROUP_NAME, TEXEL_GROUP_NAME):
        group = bpy.data.node_groups.get(group_name)
        if group is None or any(name not in group.nodes for name in MODE_NODES.values()):
            continue                  # not made yet, or a texel group of an older version (rebuilt on use)
        for key, name in MODE_NODES.items():
            group.nodes[name].outputs[0].default_value = 1.0 if mode == key else 0.0
        if mode == "DIFFERENCE":
            group.nodes[MODE_NODES["DECODED"]].outputs[0].default_value = 1.0


DEFAULT_BASE = (0.8, 0.8, 0.8)


def preview_material(base_color=DEFAULT_BASE, name=MATERIAL_NAME):
    """A material that emits the PRT shading (so any render engine shows exactly E/pi * base)."""
    material = bpy.data.materials.get(name)
    if material is None:
        material = bpy.data.materials.new(name)
        material.use_nodes = True
        material[PREVIEW_MATERIAL_TAG] = True        # the bounces read the mesh's own material under it
        nodes, links = material.node_tree.nodes, material.node_tree.links
        nodes.clear()
        group = nodes.new('ShaderNodeGroup')
        group.node_tree = ensure_preview_group()
        group.inputs["Base Color"].default_value = (*base_color[:3], 1.0)
        emit_group_colour(nodes, links, group, x=-300)
    return material


def emit_group_colour(nodes, links, group, x):
    """Emission of the preview group's Color into the material output (the preview is unlit: the
    group's colour is the PRT shading itself); the group stands at x, the two nodes right of it."""
    emission = nodes.new('ShaderNodeEmission')
    output = nodes.new('ShaderNodeOutputMaterial')
    links.new(group.outputs["Color"], emission.inputs["Color"])
    links.new(emission.outputs["Emission"], output.inputs["Surface"])
    group.location, emission.location, output.location = (x, 0), (x + 300, 0), (x + 550, 0)
    return emission, output


def uses_preview_group(material):
    """Whether a material's node tree has the SHPRT Preview group in it."""
    tree = getattr(material, "node_tree", None) if material is not None else None
    return tree is not None and any(n.type == 'GROUP' and n.node_tree is not None and n.node_tree.name == GROUP_NAME
                                    for n in tree.nodes)


def material_base_color(material):
    """(r, g, b) base colour of a material: its Principled BSDF's Base Color value (a texture
    linked there is not followed), else its viewport colour."""
    tree = getattr(material, "node_tree", None)
    for node in tree.nodes if tree is not None else ():
        if node.type == 'BSDF_PRINCIPLED':
            return tuple(node.inputs["Base Color"].default_value[:3])
    return tuple(material.diffuse_color[:3])


def shows_preview(obj):
    """Whether an object's material (the first slot, as the object shows it) is a preview material."""
    return obj.type == 'MESH' and bool(obj.material_slots) and uses_preview_group(obj.material_slots[0].material)


def assign_preview(obj):
    """Show the bake on ``obj``: a mesh with no material gets the grey preview material; an object
    with materials gets, in each slot, a preview material with that material's base colour,
    linked to the object (slot.link = 'OBJECT'), so the mesh's own materials stay as they were
    and setting the slots back to 'DATA' shows them again. Returns the materials assigned."""
    # A texel preview's material left in a mesh's own slot counts as none: its bake was replaced (the
    # maps it read are gone), and this bake is the mesh's now.
    if not obj.material_slots or all(slot.material is None or is_texel_preview(slot.material)
                                     for slot in obj.material_slots):
        material = preview_material()
        if obj.material_slots:
            for slot in obj.material_slots:
                slot.link, slot.material = 'DATA', material
        else:
            obj.data.materials.append(material)
        return [material]
    assigned = []
    for slot in obj.material_slots:
        source = slot.material if slot.link == 'DATA' else (obj.data.materials[slot.slot_index]
                                                            if slot.slot_index < len(obj.data.materials) else None)
        if source is None or uses_preview_group(source):
            material = source or preview_material()
        else:
            material = preview_material(material_base_color(source), f"{MATERIAL_NAME} ({source.name})")
            group = next(n for n in material.node_tree.nodes if n.type == 'GROUP')
            group.inputs["Base Color"].default_value = (*material_base_color(source)[:3], 1.0)   # followed
        slot.link = 'OBJECT'
        slot.material = material
        assigned.append(material)
    return assigned

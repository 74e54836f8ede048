"""Reading what a texel bake needs from a mesh: its UV triangles, and the tangent-space normal maps of its materials.

The UVs, tangents and material indices come from the object's evaluated mesh, in the
order of the bake target's loop triangles (scene/bake_inputs.py: mesh_arrays), so
triangle j here is triangle j of the target's arrays.

Normal maps (core/texels/normal_maps.py): a material counts when its output's
Surface is a shader whose Normal input is fed by a Normal Map node in tangent space,
whose Color is fed by an Image Texture node with an image. The image is sampled at the
bake's UV map and the tangents are the Normal Map node's UV map's (the bake's when the
node names none), computed by mesh.calc_tangents as Blender does (MikkTSpace).

"Fed by" follows what only passes a value on (:func:`feeding_node`): Reroute nodes, node
groups (into a group through its Group Output, out again through its Group Input) and,
for the Normal, Bump nodes' own Normal input: a Bump node adds the derivative of its
Height to the normal under it, which a texel bake does not follow (it would need the
height's slope at every texel, from whatever nodes make it), so a Bump node with a
linked Height gets a note naming the material, and the texels take the normal under it
(the Normal Map's, or the mesh's). Anything else in between (mix nodes, a muted node or
link, another vector into the image) is not followed: the material bakes with the
plain normal, and a note names the material and the node.
"""

import numpy as np

from ...core.texels.coverage import check_uv_range
from .materials import own_materials


class TexelInputError(ValueError):
    """A mesh cannot be baked into texels as it is; the message names the object and the setting."""


class NormalMap:
    """One material's tangent-space normal map: pixels (h, w, 3) float32 linear (row 0 at v = 0), strength,
    uv_map (the name whose tangents it uses), and the material's name."""

    def __init__(self, material, pixels, strength, uv_map):
        self.material, self.pixels, self.strength, self.uv_map = material, pixels, strength, uv_map


class TexelInputs:
    """uv_name : the UV map used; uv_triangles (t, 3, 2) float64; material_index (t,) int64;
    normal_maps : {material slot index: NormalMap}; tangents : {uv name: ((t, 3, 3) float64 world
    tangents per triangle corner, (t, 3) float64 signs)}; notes : list of str."""

    def __init__(self, uv_name, uv_triangles, material_index, normal_maps, tangents, notes):
        self.uv_name, self.uv_triangles, self.material_index = uv_name, uv_triangles, material_index
        self.uv_hash = None          # uv_digest of the UV map baked (read_texel_inputs)
        self.normal_maps, self.tangents, self.notes = normal_maps, tangents, notes


def chosen_uv_name(obj, uv):
    """The UV map a texel bake of obj uses (``uv`` or the active one); TexelInputError when there is none."""
    layers = obj.data.uv_layers
    if len(layers) == 0:
        raise TexelInputError(f"object '{obj.name}' has no UV map to bake texels into: unwrap it (UV > Unwrap) "
                              f"or bake --target vertices")
    if uv is None:
        return layers.active.name if layers.active is not None else layers[0].name
    if uv not in layers:
        names = ", ".join(f"'{layer.name}'" for layer in layers)
        raise TexelInputError(f"object '{obj.name}' has no UV map '{uv}' (--uv); it has {names}")
    return uv


def check_uv_map(obj, uv):
    """Check before any work that obj's UV map exists and lies in [0, 1]; returns its name."""
    name = chosen_uv_name(obj, uv)
    data = obj.data.uv_layers[name].uv
    values = np.empty(len(data) * 2, dtype=np.float32)
    data.foreach_get("vector", values)
    problem = check_uv_range(values.reshape(-1, 2))
    if problem is not None:
        raise TexelInputError(f"object '{obj.name}': UV map '{name}' has {problem}; UDIM tiles and wrapped UVs "
                              f"are not supported: pack the UVs into [0, 1] (tile 1001)")
    return name


#: Links followed through Reroutes and node groups at most (a guard against a group that feeds itself).
MAX_LINK_STEPS = 256


def _group_output(tree):
    """The active Group Output node of a node group's tree (the one Blender evaluates), or None."""
    outputs = [n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"]
    return next((n for n in outputs if n.is_active_output), outputs[0] if outputs else None)


def _by_identifier(sockets, identifier):
    return next((s for s in sockets if s.identifier == identifier), None)


def feeding_node(socket, groups=()):
    """(node, groups) whose output feeds input ``socket``, passed through Reroute nodes and node groups,
    or (None, groups) when nothing is linked there (the socket's own value). ``groups``: the group nodes
    the socket lies inside, outermost first; the node found may lie deeper or shallower. A muted link
    feeds nothing, as in Blender."""
    for _ in range(MAX_LINK_STEPS):
        links = [link for link in socket.links if link.is_valid and not link.is_muted] if socket.is_linked else []
        if not links:
            return None, groups
        node, output = links[0].from_node, links[0].from_socket
        if node.bl_idname == "NodeReroute" and not node.mute:
            socket = node.inputs[0]
        elif node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None and not node.mute:
            inner = _group_output(node.node_tree)
            socket = _by_identifier(inner.inputs, output.identifier) if inner is not None else None
            if socket is None:
                return None, groups
            groups = groups + (node,)
        elif node.bl_idname == "NodeGroupInput" and groups:
            socket = _by_identifier(groups[-1].inputs, output.identifier)
            groups = groups[:-1]
            if socket is None:
                return None, groups
        else:
            return node, groups
    return None, groups


#: Shader nodes passed through to the first shader with a Normal input (materials.py's albedo
#: reader takes the first BSDF through the same nodes, so both read the same shader).
_SHADER_MIXERS = {"ShaderNodeMixShader", "ShaderNodeAddShader"}


def _shader_with_normal(node, groups, depth=0):
    """(node, groups): ``node`` if it has a Normal input, else the first such shader feeding it through
    Mix and Add Shader nodes (their shader inputs in order), or (None, groups)."""
    if node is None or depth > MAX_LINK_STEPS:
        return None, groups
    if node.inputs.get("Normal") is not None:
        return node, groups
    if node.bl_idname in _SHADER_MIXERS:
        for socket in node.inputs:
            if socket.type == "SHADER":
                found, inner = _shader_with_normal(*feeding_node(socket, groups), depth + 1)
                if found is not None:
                    return found, inner
    return None, groups


def _image_normal_map(material):
    """(NormalMap or None, notes: list of str naming the material) of a material's tangent-space normal map."""
    if material is None or material.node_tree is None:
        return None, []
    tree = material.node_tree
    output = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.is_active_output),
                  None) or next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"), None)
    if output is None:
        return None, []
    shader, groups = _shader_with_normal(*feeding_node(output.inputs["Surface"]))
    normal = shader.inputs.get("Normal") if shader is not None else None
    if normal is None:
        return None, []
    node, groups = feeding_node(normal, groups)
    named = f"material '{material.name}'"
    notes = []
    # A muted Bump passes its Normal input on (its internal link), as Cycles renders it.
    while node is not None and node.bl_idname == "ShaderNodeBump":
        if not node.mute and feeding_node(node.inputs["Height"], groups)[0] is not None:
            notes.append(f"{named}: its Bump node '{node.name}' adds a height's slope, which the texel bake does "
                         f"not follow: the texels take the normal under the Bump node")
        node, groups = feeding_node(node.inputs["Normal"], groups)
    if node is None:
        return None, notes
    plain = "so the texel bake uses the mesh's normal"
    if node.bl_idname != "ShaderNodeNormalMap":
        return None, notes + [f"{named}: its Normal input comes from a {node.bl_idname} node, not a Normal Map "
                              f"node, {plain}"]
    if node.mute:
        return None, notes + [f"{named}: its Normal Map node '{node.name}' is muted, {plain}"]
    if node.space != 'TANGENT':
        return None, notes + [f"{named}: Normal Map node in {node.space} space is not supported (tangent space "
                              f"only), {plain}"]
    texture, _ = feeding_node(node.inputs["Color"], groups)
    if texture is None or texture.bl_idname != "ShaderNodeTexImage" or texture.image is None or texture.mute:
        return None, notes + [f"{named}: its Normal Map's Color is not an Image Texture with an image, {plain}"]
    if node.inputs["Strength"].is_linked:
        return None, notes + [f"{named}: a linked normal-map Strength is not supported, {plain}"]
    if feeding_node(texture.inputs["Vector"], groups)[0] is not None:
        notes.append(f"{named}: its normal map image '{texture.image.name}' takes a linked Vector (a mapping "
                     f"the texel bake does not follow): the image is sampled at the UV map "
                     f"'{node.uv_map or 'of the bake'}' as it is")
    image = texture.image
    width, height = image.size
    if width == 0 or height == 0:
        return None, notes + [f"{named}: normal map image '{image.name}' has no pixels, {plain}"]
    buffer = np.empty(width * height * image.channels, dtype=np.float32)
    image.pixels.foreach_get(buffer)
    pixels = buffer.reshape(height, width, image.channels)[..., :3]
    return NormalMap(material.name, pixels, float(node.inputs["Strength"].default_value), node.uv_map or None), notes


def uv_digest(mesh, uv_name):
    """Digest of a mesh's UV map ``uv_name`` (its float32 corner coordinates), or None when it has none:
    what a texel bake records to tell, at export and in the panel, that its UVs changed since."""
    from ...core.bake.staleness import array_digest
    layer = mesh.uv_layers.get(uv_name)
    if layer is None:
        return None
    uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    if len(uv):
        layer.uv.foreach_get("vector", uv)
    return array_digest(uv)


def read_texel_inputs(obj, depsgraph, uv_name, triangle_count, matrix_world):
    """TexelInputs of obj's evaluated mesh (triangle_count: the target's loop triangles, to check they match)."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    notes = []
    try:
        mesh.calc_loop_triangles()
        if len(mesh.loop_triangles) != triangle_count:
            raise TexelInputError(f"object '{obj.name}': its evaluated mesh changed while baking")
        tri_corners = np.empty(triangle_count * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("loops", tri_corners)
        tri_corners = tri_corners.reshape(-1, 3)
        material_index = np.empty(triangle_count, dtype=np.int32)
        mesh.loop_triangles.foreach_get("material_index", material_index)
        layer = mesh.uv_layers.get(uv_name)
        if layer is None:
            raise TexelInputError(f"object '{obj.name}': its evaluated mesh has no UV map '{uv_name}' (a modifier "
                                  f"removed it?)")
        uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
        layer.uv.foreach_get("vector", uv)
        uv_triangles = uv.reshape(-1, 2).astype(np.float64)[tri_corners]
        normal_maps = {}
        for slot, material in enumerate(own_materials(obj)):
            found, material_notes = _image_normal_map(material)
            if found is not None:
                normal_maps[slot] = found
            notes += [f"object '{obj.name}': {note}" for note in material_notes]
        tangents = {}
        for name in {nm.uv_map or uv_name for nm in normal_maps.values()}:
            tangents[name] = _tangents(obj, mesh, name, tri_corners, matrix_world)
        inputs = TexelInputs(uv_name, uv_triangles, material_index.astype(np.int64), normal_maps, tangents, notes)
        inputs.uv_hash = uv_digest(mesh, uv_name)
        return inputs
    finally:
        evaluated.to_mesh_clear()


def _tangents(obj, mesh, name, tri_corners, matrix_world):
    """((t, 3, 3) world tangents, (t, 3) signs) per triangle corner from mesh.calc_tangents(uvmap=name)."""
    if name not in mesh.uv_layers:
        raise TexelInputError(f"object '{obj.name}': a Normal Map node uses UV map '{name}', which the mesh lacks")
    try:
        mesh.calc_tangents(uvmap=name)
    except RuntimeError as error:
        raise TexelInputError(f"object '{obj.name}': Blender cannot compute tangents for its normal map "
                              f"({str(error).strip()}); triangulate n-gons first") from None
    count = len(mesh.loops)
    tangent = np.empty(count * 3, dtype=np.float32)
    sign = np.empty(count, dtype=np.float32)
    mesh.loops.foreach_get("tangent", tangent)
    mesh.loops.foreach_get("bitangent_sign", sign)
    mesh.free_tangents()
    m = np.array(matrix_world, dtype=np.float64)[:3, :3]
    # A tangent is a direction along the surface: it moves with the matrix itself.
    world = tangent.reshape(-1, 3).astype(np.float64) @ m.T
    # A mirroring matrix flips the bitangent's handedness relative to the normal.
    flip = -1.0 if np.linalg.det(m) < 0 else 1.0
    return world[tri_corners], sign.astype(np.float64)[tri_corners] * flip

"""The diffuse albedo of a mesh's surfaces, per triangle corner, for the bounce gather.

What a ray that hits a surface sees of its colour (core/bake/bounces.py: SurfaceAlbedo).
Read from the material of each triangle, the way Cycles would shade it diffusely:

- the Base Color of a Principled BSDF, or the Color of a Diffuse BSDF, connected to the
  material output's Surface (directly, or through a Mix Shader's first BSDF found);
- that input unconnected: its constant colour;
- connected to an Image Texture: the image sampled at the hit's UV (the node's UV Map
  node if it has one, else the mesh's active render UV map), bilinear, repeating;
- connected to a Color Attribute (or Attribute) node: that colour attribute, per corner;
- a material without nodes: its viewport Base Color (material.diffuse_color);
- no material: Cycles' default surface, a diffuse 0.8 grey (DEFAULT_ALBEDO).

Anything else (a procedural texture, a math chain, an unreadable image) falls back to
FALLBACK_ALBEDO with a note naming the material. Albedo outside [0, 1] is clamped with a
note (an albedo above 1 would create energy; Cycles clamps nothing, but a bake that adds
light every bounce never converges). Emission is not read: out of scope.
"""

import numpy as np

from .image_pixels import ImageNeedsRender, ImageReadError, read_image_pixels

#: Cycles renders a surface with no material as a diffuse BSDF of this grey.
DEFAULT_ALBEDO = (0.8, 0.8, 0.8)
#: What a material whose colour cannot be read reflects (with a note): Blender's
#: default Base Color, so a user who never set one sees what Cycles shows.
FALLBACK_ALBEDO = (0.8, 0.8, 0.8)
#: A custom property the preview materials carry (blender/preview/): a slot linked to the object
#: showing one of them hides the mesh's own material, which a bake reads instead (own_materials).
PREVIEW_MATERIAL_TAG = "shprt_preview"
#: The texel preview's materials are named "<this> (<object>)" (blender/preview/texel_material.py).
TEXEL_PREVIEW_PREFIX = "SHPRT Texel Preview"


def is_texel_preview(material):
    """Whether a material is a texel preview's (it reads a texel bake's maps)."""
    return (material is not None and bool(material.get(PREVIEW_MATERIAL_TAG))
            and material.name.startswith(TEXEL_PREVIEW_PREFIX + " ("))


def release_preview_slots(obj, texels):
    """Give back the mesh's own materials where a preview of the bake just replaced was linked to the
    object over them (the previews' slot.link = 'OBJECT'): the texel preview's when ``texels``, else
    the vertex preview's. A preview material in a mesh's own slot (a mesh that had none) stays: the
    mesh's materials are what a bake with bounces read, and its fingerprint of them."""
    for slot in obj.material_slots:
        material = slot.material
        if (slot.link == 'OBJECT' and material is not None and material.get(PREVIEW_MATERIAL_TAG)
                and is_texel_preview(material) == texels):
            slot.material = None
            slot.link = 'DATA'


def drop_replaced_previews(mesh, texels):
    """Empty the material list of a mesh whose only materials are previews of the bake just replaced (texel
    previews when ``texels``, else vertex previews): what showing that bake gave a mesh that had none. They
    read attributes or maps that are gone (black, or pink). The bake's albedo fingerprint does not change:
    it reads such a preview as no material (own_materials), and no material as a slot without one.
    Returns whether it did."""
    materials = mesh.materials
    if len(materials) and all(m is not None and m.get(PREVIEW_MATERIAL_TAG) and is_texel_preview(m) == texels
                              for m in materials):
        materials.clear()
        return True
    return False


def drop_preview_only_materials(mesh):
    """Empty the material list of a mesh whose only materials are preview materials (what showing a bake
    gave a mesh that had none), for Clear: without the bake they shade black (or pink, their maps gone).
    Returns whether it did."""
    materials = mesh.materials
    if len(materials) and all(m is not None and m.get(PREVIEW_MATERIAL_TAG) for m in materials):
        materials.clear()
        return True
    return False


def own_materials(obj):
    """The material of each of obj's slots as a bake reads it (the bounces' colour, the texels' normal
    maps, the albedo fingerprint): the slot's, except where a preview material (PREVIEW_MATERIAL_TAG)
    is linked to the object over the mesh's own material: then the mesh's; and a preview material in
    the mesh's own slot (what Preview After Bake gives a mesh that had no material) reads as no
    material, so that the bake after it reads what the bake before it read."""
    out = []
    for slot in obj.material_slots:
        material = slot.material
        if material is not None and material.get(PREVIEW_MATERIAL_TAG):
            linked_over = slot.link == 'OBJECT' and slot.slot_index < len(obj.data.materials)
            material = obj.data.materials[slot.slot_index] if linked_over else None
            if material is not None and material.get(PREVIEW_MATERIAL_TAG):
                material = None
        out.append(material)
    return out

_BSDF_COLOUR_INPUTS = {"BSDF_PRINCIPLED": "Base Color", "BSDF_DIFFUSE": "Color"}


class PartAlbedo:
    """One part's albedo: corner_albedo (t, 3, 3), texture_index (t,) int (-1 none) into
    ``textures`` ((h, w, 3) float), corner_uvs (t, 3, 2) or None."""

    def __init__(self, corner_albedo, texture_index, corner_uvs, textures):
        self.corner_albedo, self.texture_index = corner_albedo, texture_index
        self.corner_uvs, self.textures = corner_uvs, textures


def _linked_node(socket):
    links = socket.links if socket.is_linked else ()
    return links[0].from_node if links else None


def _find_bsdf(node, depth=0):
    """The first Principled or Diffuse BSDF feeding ``node`` (through Mix/Add shaders), or None."""
    if node is None or depth > 8:
        return None
    if node.type in _BSDF_COLOUR_INPUTS:
        return node
    if node.type in {"MIX_SHADER", "ADD_SHADER"}:
        for socket in node.inputs:
            if socket.type == "SHADER":
                found = _find_bsdf(_linked_node(socket), depth + 1)
                if found is not None:
                    return found
    return None


def material_colour_source(material):
    """How a material's diffuse colour is read: ('constant', rgb) | ('image', image, uv_map or None)
    | ('attribute', name or None) | ('fallback', reason)."""
    if material is None:
        return ("constant", DEFAULT_ALBEDO)
    if material.node_tree is None:          # (use_nodes is deprecated in Blender 5: a tree means nodes)
        return ("constant", tuple(material.diffuse_color[:3]))
    output = material.node_tree.get_output_node("CYCLES")
    if output is None:
        return ("fallback", "no material output")
    bsdf = _find_bsdf(_linked_node(output.inputs["Surface"]))
    if bsdf is None:
        return ("fallback", "no Principled or Diffuse BSDF at its output")
    socket = bsdf.inputs[_BSDF_COLOUR_INPUTS[bsdf.type]]
    source = _linked_node(socket)
    if source is None:
        return ("constant", tuple(socket.default_value[:3]))
    if source.type == "TEX_IMAGE" and source.image is not None:
        uv_node = _linked_node(source.inputs["Vector"])
        if uv_node is not None and uv_node.type != "UVMAP":
            return ("fallback", f"its image texture's coordinates come from a '{uv_node.bl_idname}' node")
        return ("image", source.image, uv_node.uv_map if uv_node is not None and uv_node.uv_map else None)
    if source.type == "VERTEX_COLOR":
        return ("attribute", source.layer_name or None)
    if source.type == "ATTRIBUTE" and source.attribute_type == "GEOMETRY":
        return ("attribute", source.attribute_name or None)
    return ("fallback", f"its colour comes from a '{source.bl_idname}' node")


def read_corner_colours(mesh, name):
    """(c, 3) float linear colours of a colour attribute per corner, or None."""
    colors = mesh.color_attributes
    attribute = colors.get(name) if name else (colors[colors.render_color_index]
                                               if len(colors) and colors.render_color_index >= 0 else None)
    if attribute is None:
        return None
    values = np.empty(len(attribute.data) * 4, dtype=np.float32)
    # 'color' reads linear for both FLOAT_COLOR and BYTE_COLOR (Blender converts sRGB bytes).
    attribute.data.foreach_get("color", values)
    values = values.reshape(-1, 4)[:, :3].astype(np.float64)
    if attribute.domain == "POINT":
        corners = np.empty(len(mesh.loops), dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", corners)
        return values[corners]
    if attribute.domain == "CORNER":
        return values
    return None


def read_corner_uvs(mesh, name):
    """(c, 2) float64 UVs per corner of the named UV map (default: the active render one), or None."""
    layers = mesh.uv_layers
    layer = layers.get(name) if name else next((l for l in layers if l.active_render), layers.active)
    if layer is None:
        return None
    uvs = np.empty(len(layer.uv) * 2, dtype=np.float32)
    layer.uv.foreach_get("vector", uvs)
    return uvs.reshape(-1, 2).astype(np.float64)


def read_part_albedo(mesh, materials, triangle_corners, notes, override=None, image_cache=None):
    """PartAlbedo of a mesh's loop triangles.

    mesh : an (evaluated) Mesh whose loop_triangles are the part's triangles, in order.
    materials : the object's material per slot (None for an empty slot).
    triangle_corners : (t, 3) int64 corner indices of its loop triangles.
    notes : list to which a note is added once per material read as a fallback or clamped.
    override : optional (3,) RGB for every surface (--albedo).
    image_cache : dict image name -> (h, w, 3) pixels or None, shared across parts.
    """
    t = triangle_corners.shape[0]
    if override is not None:
        return PartAlbedo(np.broadcast_to(np.asarray(override, float), (t, 3, 3)).copy(),
                          np.full(t, -1, dtype=np.int64), None, [])
    image_cache = {} if image_cache is None else image_cache
    slot_of = np.zeros(t, dtype=np.int64)
    if t and len(mesh.loop_triangles) == t:
        mesh.loop_triangles.foreach_get("material_index", slot_of_buffer := np.empty(t, dtype=np.int32))
        slot_of = slot_of_buffer.astype(np.int64)
    corner_albedo = np.empty((t, 3, 3))
    texture_index = np.full(t, -1, dtype=np.int64)
    textures, corner_uvs = [], None
    slots = list(materials) or [None]
    slot_of = np.clip(slot_of, 0, len(slots) - 1)
    for slot, material in enumerate(slots):
        rows = np.flatnonzero(slot_of == slot)
        if rows.size == 0:
            continue
        label = f"material '{material.name}'" if material is not None else "no material"
        source = material_colour_source(material)
        colour = None
        if source[0] == "constant":
            colour = np.asarray(source[1], dtype=np.float64)
        elif source[0] == "attribute":
            values = read_corner_colours(mesh, source[1])
            if values is None:
                source = ("fallback", f"its colour attribute '{source[1] or '(render color)'}' is not on mesh "
                                      f"'{mesh.name}'")
            else:
                corner_albedo[rows] = values[triangle_corners[rows]]
        elif source[0] == "image":
            image, uv_name = source[1], source[2]
            uvs = read_corner_uvs(mesh, uv_name)
            if image.name not in image_cache:
                try:
                    image_cache[image.name] = read_image_pixels(image)[0][..., :3].astype(np.float64)
                except (ImageReadError, ImageNeedsRender) as error:
                    image_cache[image.name] = None
                    notes.append(f"{label}: {error}")
            pixels = image_cache[image.name]
            if pixels is None or uvs is None:
                source = ("fallback", f"its image '{image.name}' or its UV map cannot be read")
            else:
                if corner_uvs is None:
                    corner_uvs = np.zeros((t, 3, 2))
                corner_uvs[rows] = uvs[triangle_corners[rows]]
                corner_albedo[rows] = 1.0
                texture_index[rows] = len(textures)
                textures.append(pixels)
                _note_clamped(pixels, label, notes)
        if source[0] == "fallback":
            notes.append(f"{label}: albedo cannot be read ({source[1]}); bounces use {FALLBACK_ALBEDO}")
            colour = np.asarray(FALLBACK_ALBEDO, dtype=np.float64)
        if colour is not None:
            corner_albedo[rows] = colour
        _note_clamped(corner_albedo[rows], label, notes)
    return PartAlbedo(corner_albedo, texture_index, corner_uvs, textures)


def _note_clamped(values, label, notes):
    if values.size and (np.nanmin(values) < 0 or np.nanmax(values) > 1 or not np.all(np.isfinite(values))):
        notes.append(f"{label}: albedo outside [0, 1] clamped to it")


def merge_part_albedo(parts):
    """One core SurfaceAlbedo argument set from a list of PartAlbedo: (corner_albedo, texture_index,
    corner_uvs or None, textures)."""
    corner_albedo = np.concatenate([p.corner_albedo for p in parts]) if parts else np.zeros((0, 3, 3))
    texture_index, textures, uvs, any_uv = [], [], [], False
    for p in parts:
        texture_index.append(np.where(p.texture_index >= 0, p.texture_index + len(textures), -1))
        textures += p.textures
        any_uv |= p.corner_uvs is not None
        uvs.append(p.corner_uvs if p.corner_uvs is not None else np.zeros((p.corner_albedo.shape[0], 3, 2)))
    corner_uvs = np.concatenate(uvs) if any_uv else None
    index = np.concatenate(texture_index) if texture_index else np.zeros(0, dtype=np.int64)
    return np.nan_to_num(corner_albedo, nan=0.0), index, corner_uvs, textures

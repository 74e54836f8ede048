"""Scenes and read-back helpers for the texel-bake tests (test_bake_texels*.py)."""

import bpy  # before bmesh, which is bpy's

import bmesh
import numpy as np
from mathutils import Matrix

from shprt_addon.blender.bake.texel_bake import bake_texels
from shprt_addon.core.bake.transfer import TransferSettings
from shprt_addon.core.texels.texel_settings import TexelSettings


def _object(bm, name, scene, smooth=True):
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    mesh.shade_smooth() if smooth else mesh.shade_flat()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def uv_grid(scene, name="grid", segments=8, size=2.0, location=(0, 0, 0)):
    """A flat +Z square whose UV map 'UVMap' spans [0, 1]^2 (bmesh's grid UVs)."""
    bm = bmesh.new()
    bm.loops.layers.uv.new("UVMap")          # calc_uvs fills an existing layer
    bmesh.ops.create_grid(bm, x_segments=segments, y_segments=segments, size=size / 2,
                          matrix=Matrix.Translation(location), calc_uvs=True)
    return _object(bm, name, scene)


def uv_sphere(scene, name="sphere", segments=32, rings=16, radius=0.5, location=(0, 0, 0)):
    """A smooth UV sphere with bmesh's own UVs (islands in [0, 1])."""
    bm = bmesh.new()
    bm.loops.layers.uv.new("UVMap")
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=radius,
                              matrix=Matrix.Translation(location), calc_uvs=True)
    return _object(bm, name, scene)


def texel_bake(objects, width=32, height=None, rays=64, samples=4, dilate=None, uv=None, folder=None, **kwargs):
    settings = TransferSettings(bands=3, rays=rays)
    texels = TexelSettings(width, height or width, uv, samples, dilate)
    return bake_texels(list(objects), bpy.context.evaluated_depsgraph_get(), settings, texels, folder, **kwargs)


def image_rgba(name):
    """(h, w, 4) float32 pixels of image ``name`` (row 0 at v = 0)."""
    image = bpy.data.images[name]
    w, h = image.size
    out = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(out)
    return out.reshape(h, w, 4)


def texel_transfer(object_name, maps=3):
    """(h, w, 9) float64 transfer from the <object>_SHPRT_T0..T2 images, and (h, w) bool filled (alpha)."""
    parts = [image_rgba(f"{object_name}_SHPRT_T{i}") for i in range(maps)]
    return np.concatenate([p[..., :3] for p in parts], axis=2).astype(np.float64), parts[0][..., 3] > 0


def uv_triangles_of(obj, uv="UVMap"):
    """(t, 3, 2) float64 UV triangles of obj's loop triangles."""
    mesh = obj.data
    mesh.calc_loop_triangles()
    corners = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", corners)
    values = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    mesh.uv_layers[uv].uv.foreach_get("vector", values)
    return values.reshape(-1, 2).astype(np.float64)[corners.reshape(-1, 3)]


def sphere_over_red_floor(scene):
    """(sphere, floor): a white UV sphere (48 x 24, radius 0.5) at the origin over a red 4 m floor
    0.55 below its centre, both with diffuse materials: the colour-bleeding scene of the texel
    bounce test and benchmarks/measure_texel_bounces.py."""
    from bounce_scenes import diffuse_material
    sphere = uv_sphere(scene, segments=48, rings=24)
    floor = uv_grid(scene, "floor", segments=2, size=4, location=(0, 0, -0.55))
    floor.data.materials.append(diffuse_material("red", (0.9, 0.1, 0.1)))
    sphere.data.materials.append(diffuse_material("white", (0.8, 0.8, 0.8)))
    bpy.context.view_layer.update()
    return sphere, floor


def sphere_corner_uvs(obj, uv="UVMap"):
    """(uvs (c, 2) float64, corner vertices (c,) int32, inner (c,) bool) of a UV sphere's corners.

    inner keeps the corners away from the map's border columns (u = 0 and 1 wrap across the
    seam) and the poles, where a bilinear read of a texel map mixes both sides.
    """
    mesh = obj.data
    values = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    mesh.uv_layers[uv].uv.foreach_get("vector", values)
    uvs = values.reshape(-1, 2).astype(np.float64)
    corners = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corners)
    inner = (uvs[:, 0] > 0.01) & (uvs[:, 0] < 0.99) & (uvs[:, 1] > 0.05) & (uvs[:, 1] < 0.95)
    return uvs, corners, inner


def smart_unwrap(obj, margin=0.05):
    """Replace obj's UVs by Smart UV Project's islands (separate islands with margins between them)."""
    bpy.context.view_layer.objects.active = obj
    for other in bpy.context.view_layer.objects:
        other.select_set(other == obj)
    bpy.ops.object.mode_set(mode='EDIT')
    bpy.ops.mesh.select_all(action='SELECT')
    bpy.ops.uv.smart_project(island_margin=margin)
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


def normal_map_material(obj, colour, size=4, strength=1.0, name="bumpy"):
    """Give obj a material whose Principled BSDF's Normal comes from a tangent-space Normal Map node
    reading a size x size Non-Color image filled with ``colour`` (linear RGB); returns the image."""
    image = bpy.data.images.new(name + "_normal", size, size, alpha=False, float_buffer=True)
    image.colorspace_settings.name = 'Non-Color'
    pixels = np.tile(np.r_[np.asarray(colour, dtype=np.float32), 1.0], size * size)
    image.pixels.foreach_set(pixels)
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    tree = material.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    normal_map = tree.nodes.new("ShaderNodeNormalMap")
    normal_map.inputs["Strength"].default_value = strength
    texture = tree.nodes.new("ShaderNodeTexImage")
    texture.image = image
    tree.links.new(texture.outputs["Color"], normal_map.inputs["Color"])
    tree.links.new(normal_map.outputs["Normal"], bsdf.inputs["Normal"])
    obj.data.materials.append(material)
    return image


#: The ways routed_normal_map_material puts a Normal Map node between the image and the shader.
ROUTES = ("reroute", "group", "bump", "vector-math", "mapped")


def routed_normal_map_material(obj, colour, route, size=4, name="routed"):
    """normal_map_material, with the Normal Map reached another way: 'reroute' (two Reroute nodes
    between it and the shader), 'group' (the Normal Map inside a node group, its Color through the
    group's input from the Image Texture outside, its Normal through a Reroute to the group's output),
    'bump' (a Bump node between it and the shader, the Bump's Height from a Noise Texture), or
    'vector-math' (a Normalize node between it and the shader: not followed), or 'mapped' (the Normal Map
    direct, its image's Vector from a Mapping node: sampled without the mapping). Returns the material."""
    normal_map_material(obj, colour, size=size, name=name)
    material = obj.data.materials[-1]
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    bsdf = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    normal_map = next(n for n in nodes if n.bl_idname == "ShaderNodeNormalMap")
    texture = next(n for n in nodes if n.bl_idname == "ShaderNodeTexImage")
    if route == "reroute":
        first, second = nodes.new("NodeReroute"), nodes.new("NodeReroute")
        links.new(normal_map.outputs["Normal"], first.inputs[0])
        links.new(first.outputs[0], second.inputs[0])
        links.new(second.outputs[0], bsdf.inputs["Normal"])
    elif route == "group":
        group = bpy.data.node_groups.new(name + " normals", "ShaderNodeTree")
        group.interface.new_socket("Colour", in_out='INPUT', socket_type='NodeSocketColor')
        group.interface.new_socket("Normal", in_out='OUTPUT', socket_type='NodeSocketVector')
        group_in, group_out = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
        inner = group.nodes.new("ShaderNodeNormalMap")
        reroute = group.nodes.new("NodeReroute")
        group.links.new(group_in.outputs["Colour"], inner.inputs["Color"])
        group.links.new(inner.outputs["Normal"], reroute.inputs[0])
        group.links.new(reroute.outputs[0], group_out.inputs["Normal"])
        nodes.remove(normal_map)
        node = nodes.new("ShaderNodeGroup")
        node.node_tree = group
        links.new(texture.outputs["Color"], node.inputs["Colour"])
        links.new(node.outputs["Normal"], bsdf.inputs["Normal"])
    elif route == "bump":
        bump, noise = nodes.new("ShaderNodeBump"), nodes.new("ShaderNodeTexNoise")
        links.new(noise.outputs["Fac"], bump.inputs["Height"])
        links.new(normal_map.outputs["Normal"], bump.inputs["Normal"])
        links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    elif route == "vector-math":
        normalize = nodes.new("ShaderNodeVectorMath")
        normalize.operation = 'NORMALIZE'
        links.new(normal_map.outputs["Normal"], normalize.inputs[0])
        links.new(normalize.outputs["Vector"], bsdf.inputs["Normal"])
    elif route == "mapped":
        mapping, coordinates = nodes.new("ShaderNodeMapping"), nodes.new("ShaderNodeTexCoord")
        links.new(coordinates.outputs["UV"], mapping.inputs["Vector"])
        links.new(mapping.outputs["Vector"], texture.inputs["Vector"])
    else:
        raise ValueError(f"route must be one of {ROUTES}, got {route!r}")
    return material


def cycles_ao_image(scene, obj, width, height, samples, distance=1000.0, uv="UVMap"):
    """Cycles' AO bake of obj into a new W x H float image of its UV map (IMAGE_TEXTURES, no margin).

    Returns ((h, w) float64 AO, (h, w) bool: the texels Cycles baked, its alpha). The image
    node is added to every material of obj (a material is made when it has none) and made active.
    """
    from shprt_addon.blender.scene.cycles_settings import configure_cycles
    world = bpy.data.worlds.new("AOWorld")
    scene.world = world
    world.light_settings.distance = distance
    configure_cycles(scene, samples, seed=0)
    image = bpy.data.images.new("cycles_ao", width, height, alpha=True, float_buffer=True)
    image.colorspace_settings.name = 'Non-Color'
    image.pixels.foreach_set(np.zeros(width * height * 4, dtype=np.float32))
    if not obj.data.materials:
        material = bpy.data.materials.new("plain")
        material.use_nodes = True
        obj.data.materials.append(material)
    for material in obj.data.materials:
        tree = material.node_tree
        node = tree.nodes.new("ShaderNodeTexImage")
        node.image = image
        tree.nodes.active = node
    obj.data.uv_layers.active = obj.data.uv_layers[uv]
    for other in scene.objects:
        other.select_set(other == obj)
    bpy.context.view_layer.objects.active = obj
    bake_settings = scene.render.bake
    bake_settings.target = 'IMAGE_TEXTURES'
    bake_settings.margin = 0
    bpy.ops.object.bake(type='AO', target='IMAGE_TEXTURES', margin=0, use_clear=False)
    pixels = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(height, width, 4)
    return pixels[..., 0].astype(np.float64), pixels[..., 3] > 0


def panel_baked_plate(scene, target, assign_preview=False):
    """A UV grid 'plate' alone, selected and active, baked by the panel's operator into ``target``
    ('VERTICES' or 'TEXELS': 16 x 16 texels), 8 rays, Preview After Bake as ``assign_preview``."""
    plate = uv_grid(scene, "plate", segments=2)
    for obj in scene.objects:
        obj.select_set(obj is plate)
    bpy.context.view_layer.objects.active = plate
    settings = scene.shprt
    settings.bake_target, settings.rays, settings.assign_preview = target, 8, assign_preview
    settings.texel_width = settings.texel_height = 16
    assert bpy.ops.shprt.bake() == {'FINISHED'}
    return plate

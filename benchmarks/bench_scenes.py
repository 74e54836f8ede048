"""Scenes the benchmarks build with bpy (nothing here is committed as data)."""

import bpy


def suzanne_on_plane(levels, plane_subdivisions=64):
    """Reset bpy and build Suzanne subdivided ``levels`` times (applied), smooth, resting on a grid.

    Returns (suzanne, ground) objects.
    """
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=plane_subdivisions, y_subdivisions=plane_subdivisions,
                                    size=6.0, location=(0, 0, 0))
    ground = bpy.context.object
    ground.name = "Ground"
    bpy.ops.mesh.primitive_monkey_add(size=2.0, location=(0, 0, 1.0), rotation=(-0.35, 0, 0.3))
    suzanne = bpy.context.object
    suzanne.name = "Suzanne"
    if levels:
        modifier = suzanne.modifiers.new("Subdivision", 'SUBSURF')
        modifier.levels = modifier.render_levels = levels
        bpy.ops.object.modifier_apply(modifier="Subdivision")
    for polygon in suzanne.data.polygons:
        polygon.use_smooth = True
    return suzanne, ground


def mesh_from_arrays(name, vertices, faces, smooth=True):
    """A linked mesh object from arrays (the OFF armadillo)."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in vertices], [], faces)
    mesh.update()
    if smooth:
        mesh.shade_smooth()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def import_obj(path, smooth=True):
    """The first object of an OBJ import (the Stanford bunny)."""
    bpy.ops.wm.obj_import(filepath=path)
    obj = bpy.context.selected_objects[0]
    if smooth:
        obj.data.shade_smooth()
    return obj


def image_world(scene, image, name=None):
    """A new world of ``scene``: ``image`` as an equirect Environment Texture with Closest
    interpolation (the piecewise-constant function shprt's projection integrates exactly)
    into a Background. Returns the world."""
    world = bpy.data.worlds.new(name or image.name)
    scene.world = world
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    env = nodes.new('ShaderNodeTexEnvironment')
    env.image, env.interpolation = image, 'Closest'
    background, output = nodes.new('ShaderNodeBackground'), nodes.new('ShaderNodeOutputWorld')
    links.new(env.outputs['Color'], background.inputs['Color'])
    links.new(background.outputs['Background'], output.inputs['Surface'])
    return world

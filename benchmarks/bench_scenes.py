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


def read_off(path):
    """(vertices (v, 3) float64, faces list of index lists) of an OFF file."""
    import numpy as np
    with open(path) as f:
        tokens = [line.split("#")[0].split() for line in f]
    tokens = [t for t in tokens if t]
    header = tokens[0]
    start = 1
    if header[0].upper() == "OFF" and len(header) == 1:
        counts = [int(x) for x in tokens[1]]
        start = 2
    else:
        counts = [int(x) for x in header[1:4]]
    n_vertices, n_faces = counts[0], counts[1]
    vertices = np.array([[float(x) for x in t[:3]] for t in tokens[start:start + n_vertices]])
    faces = [[int(x) for x in t[1:1 + int(t[0])]] for t in tokens[start + n_vertices:start + n_vertices + n_faces]]
    return vertices, faces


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

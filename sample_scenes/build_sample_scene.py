"""Build sample_scenes/shprt_sample.blend: a few objects that shadow each other under an HDRI.

Run from the repository root with the project's venv (PyPI bpy):

    .venv/bin/python sample_scenes/build_sample_scene.py [OUT.blend]

The world is Blender's bundled CC0 "courtyard" HDRI (courtyard.exr beside this
script, licence in courtyard-LICENSE.txt) through a Mapping node rotated about Z,
so the scene exercises the direct projection path with a rotation. The objects
stand close together on a ground plane: Suzanne (subdivided once, smooth), a pillar
(flat shaded: its hard edges make the bake use the CORNER domain), a torus lifted by
a Displace modifier (a modifier that keeps the topology: the bake reads the
evaluated mesh) and a ball.
"""

import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_OUT = os.path.join(HERE, "shprt_sample.blend")
HDRI = os.path.join(HERE, "courtyard.exr")
WORLD_ROTATION_Z_DEGREES = 40.0


def _material(name, colour):
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    bsdf = material.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.8
    return material


def _finish(obj, material, smooth=True):
    obj.data.materials.append(material)
    if smooth:
        for polygon in obj.data.polygons:
            polygon.use_smooth = True
    return obj


def build_objects():
    grey = _material("Clay", (0.8, 0.8, 0.8))
    warm = _material("Terracotta", (0.8, 0.45, 0.3))
    # A fine grid, so that per-vertex transfer can show the contact shadows on it.
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=64, y_subdivisions=64, size=8.0, location=(0, 0, 0))
    _finish(bpy.context.object, grey, smooth=False).name = "Ground"
    bpy.ops.mesh.primitive_monkey_add(size=1.6, location=(0, 0, 0.85), rotation=(math.radians(-20), 0, math.radians(15)))
    suzanne = _finish(bpy.context.object, warm)
    suzanne.name = "Suzanne"
    modifier = suzanne.modifiers.new("Subdivision", 'SUBSURF')
    modifier.levels = modifier.render_levels = 1
    bpy.ops.object.modifier_apply(modifier="Subdivision")
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(1.25, 0.7, 1.0), scale=(0.45, 0.45, 2.0))
    _finish(bpy.context.object, grey, smooth=False).name = "Pillar"
    bpy.ops.mesh.primitive_torus_add(major_radius=0.7, minor_radius=0.22, location=(-1.2, 0.9, 0.92),
                                     rotation=(math.radians(90), 0, math.radians(30)))
    ring = _finish(bpy.context.object, warm)
    ring.name = "Ring"
    lift = ring.modifiers.new("Lift", 'DISPLACE')     # no texture: moves along normals by strength / 2
    lift.strength = 0.05
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(-0.9, -1.1, 0.5), segments=32, ring_count=16)
    _finish(bpy.context.object, grey).name = "Ball"


def build_world(scene):
    world = bpy.data.worlds.new("Courtyard")
    scene.world = world
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    coords = nodes.new("ShaderNodeTexCoord")
    mapping = nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(WORLD_ROTATION_Z_DEGREES))
    environment = nodes.new("ShaderNodeTexEnvironment")
    environment.image = bpy.data.images.load(HDRI)
    background = nodes.new("ShaderNodeBackground")
    output = nodes.new("ShaderNodeOutputWorld")
    links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], environment.inputs["Vector"])
    links.new(environment.outputs["Color"], background.inputs["Color"])
    links.new(background.outputs["Background"], output.inputs["Surface"])
    for i, node in enumerate((coords, mapping, environment, background, output)):
        node.location = (-900 + 220 * i, 0)


def build_camera(scene):
    from mathutils import Vector
    location, target = Vector((6.2, -7.0, 4.4)), Vector((-0.1, 0.0, 0.7))
    rotation = (target - location).to_track_quat('-Z', 'Y').to_euler()
    bpy.ops.object.camera_add(location=location, rotation=rotation)
    scene.camera = bpy.context.object
    scene.render.resolution_x, scene.render.resolution_y = 960, 540


def main(out_path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'CYCLES'
    build_objects()
    build_world(scene)
    build_camera(scene)
    bpy.context.preferences.filepaths.save_version = 0   # no .blend1 backup beside it
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out_path), compress=True, relative_remap=True)
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else DEFAULT_OUT)

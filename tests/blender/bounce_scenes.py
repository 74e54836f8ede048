"""Scenes with coloured diffuse surfaces for the bounce tests, and Cycles' full diffuse bake of them.

Imported by tests/blender/test_bake_bounces.py and benchmarks (pytest puts this folder on sys.path).
"""

import math

import bpy
import numpy as np

from bake_scenes import grid, uv_sphere
from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles

RED = (0.8, 0.05, 0.05)
GREEN = (0.05, 0.8, 0.05)
WHITE = (0.8, 0.8, 0.8)
ORANGE = (0.75, 0.3, 0.15)
#: The world's importance map resolution, as validation_scenes uses it.
WORLD_MAP_RESOLUTION = 256


def diffuse_material(name, rgb):
    """A material whose surface is one Diffuse BSDF of colour ``rgb`` (pure Lambert, no specular layer)."""
    material = bpy.data.materials.new(name)
    tree = material.node_tree
    if tree is None:            # Blender before 5 makes the tree only when asked
        material.use_nodes = True
        tree = material.node_tree
    for node in list(tree.nodes):
        tree.nodes.remove(node)
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*rgb, 1.0)
    tree.links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])
    return material


def _placed(obj, location, rotation):
    """``obj`` (made at the origin) moved to ``location`` and turned by Euler ``rotation`` about it."""
    obj.location, obj.rotation_euler = location, rotation
    return obj


def _paint(obj, material):
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return obj


def coloured_box(scene, segments=8):
    """A box open at the top and front: white floor, red wall at -X (facing in), green wall at +X
    (facing OUT: rays from inside hit its back), white back wall; a white ball floating inside.
    Returns (ball, floor, walls)."""
    white, red, green = (diffuse_material(n, c) for n, c in (("white", WHITE), ("red", RED), ("green", GREEN)))
    # The surfaces stop short of each other (floor 1.8 wide, walls 1.9): where separate meshes
    # meet at a seam, which of them a ray from the seam vertex hits is the shadow pass's
    # question (its own tests), and it would blur this comparison of the bounces.
    floor = _paint(grid(scene, "floor", segments=segments, size=1.8), white)
    # Turning +Z by 90 degrees about Y gives +X, about X gives -Y.
    red_wall = _placed(_paint(grid(scene, "red_wall", segments=segments, size=1.9), red),
                       (-1.0, 0.0, 1.0), (0.0, math.pi / 2, 0.0))                # facing +X: into the box
    green_wall = _placed(_paint(grid(scene, "green_wall", segments=segments, size=1.9), green),
                         (1.0, 0.0, 1.0), (0.0, math.pi / 2, 0.0))               # facing +X: out of the box
    back = _placed(_paint(grid(scene, "back_wall", segments=segments, size=1.9), white),
                   (0.0, 1.0, 1.0), (math.pi / 2, 0.0, 0.0))                     # facing -Y: into the box
    ball = _paint(uv_sphere(scene, "ball", segments=24, rings=12, radius=0.45, location=(0.0, 0.0, 0.6)), white)
    bpy.context.view_layer.update()
    return ball, floor, [red_wall, green_wall, back]


def mesh_on_coloured_plane(scene, segments=12):
    """A white ball resting just above an orange plane; returns (ball, plane)."""
    plane = _paint(grid(scene, "plane", segments=segments, size=6.0), diffuse_material("orange", ORANGE))
    ball = _paint(uv_sphere(scene, "ball", segments=32, rings=16, radius=0.8, location=(0.0, 0.0, 0.85)),
                  diffuse_material("white", WHITE))
    bpy.context.view_layer.update()
    return ball, plane


def full_diffuse_settings(scene, samples, bounces, seed=0):
    """Cycles at fixed samples with ``bounces`` diffuse bounces and nothing else that bounces.

    Cycles counts a bounce at every scattering after the first surface: max_bounces = 0
    is the direct light alone, 1 adds light that reached the baked point via one other
    diffuse surface, ... (measured: docs/NOTES-bounces.md), which is what shprt's N means.
    """
    configure_cycles(scene, samples, seed=seed, max_bounces=bounces)
    cycles = scene.cycles
    cycles.diffuse_bounces = bounces
    cycles.glossy_bounces = cycles.transmission_bounces = cycles.volume_bounces = 0
    cycles.transparent_max_bounces = 0
    cycles.caustics_reflective = cycles.caustics_refractive = False
    cycles.sample_clamp_direct = cycles.sample_clamp_indirect = 0.0
    if hasattr(cycles, "use_light_tree"):
        cycles.use_light_tree = True
    if scene.world is not None:
        scene.world.cycles.sampling_method = 'MANUAL'
        scene.world.cycles.sample_map_resolution = WORLD_MAP_RESOLUTION
    return scene


def cycles_full_diffuse(scene, objects, name="cycles_full"):
    """Per object, (v, 3) float64 E / pi with direct and indirect light (no COLOR: the baked surface's
    own albedo divided out), from the scene's Cycles settings."""
    values = bake_vertex_colors(scene, objects, 'DIFFUSE', name, {'DIRECT', 'INDIRECT'}, keep=False)
    return [v[:, :3].astype(np.float64) for v in values]

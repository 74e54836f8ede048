"""Helpers for validating shprt's irradiance against Cycles' DIFFUSE DIRECT vertex bake.

Imported by tests/blender/test_validate_irradiance.py (pytest puts this folder on
sys.path). What is shared with Cycles and what is not:

- The world is an equirect float image with Closest interpolation, so that Cycles
  sees the piecewise-constant function that project_world integrates exactly.
- Cycles bakes DIFFUSE with pass_filter {'DIRECT'} and no 'COLOR' into a FLOAT_COLOR
  POINT attribute: E / pi per vertex (docs/INTERFACE.md), the plain mean of the vertex's
  corners (docs/NOTES-blender.md); on a smooth mesh every corner has the vertex normal.
- Cycles kills BSDF samples below the geometric normal of the triangle being
  shaded (bsdf_diffuse_sample): on a smooth, tessellated mesh the directions above
  the vertex normal's horizon but below a corner triangle's plane (a lune) are lost
  to its BSDF samples, while its light samples keep part of them. shprt integrates
  the vertex normal's whole hemisphere. :func:`lune_allowance` bounds what Cycles
  can lose that way. Measured on an isolated UV sphere in a constant-colour world,
  where Cycles' DIFFUSE DIRECT should be exactly 1: 24x12 segments, 0.658% low
  where the mean lune share is 0.657%; 64x32, 0.085% low against 0.091%. In an
  image world with importance sampling (MIS) the light samples recover most of it:
  0.146% low on the 24x12 sphere.
"""


import bpy  # before bmesh, which is bpy's
import bmesh
import numpy as np
from mathutils import Euler, Matrix

from shprt_addon.blender.scene.cycles_settings import bake_vertex_colors, configure_cycles
from shprt_addon.core.env.equirect import equirect_directions
from shprt_addon.core.sh.basis import sh_basis

#: The world's light: 9 POSITIVE coefficients per channel (rows k = l(l+1) + m,
#: columns R, G, B), each channel with its own direction, L00 = 1 large enough that
#: the radiance is positive everywhere (min 0.045 .. 0.098, max 0.55 .. 0.69).
SH_WORLD = np.array([
    [1.00, 1.00, 1.00],
    [0.25, 0.10, 0.30],
    [0.35, 0.40, 0.20],
    [0.30, 0.20, 0.10],
    [0.12, 0.05, 0.10],
    [0.08, 0.10, 0.05],
    [0.10, 0.15, 0.05],
    [0.15, 0.05, 0.10],
    [0.09, 0.10, 0.12],
])

#: The world image: 128 x 64 texels, each the SH function at its centre.
SH_WORLD_SIZE = (128, 64)

#: Cycles' world importance map. Its default ('AUTOMATIC') rebuilds a map at 1024
#: for every bake, about 2 s here; 256 is finer than the 128 x 64 image and keeps
#: the bake unbiased (MIS is unbiased at any map resolution): the constant-world
#: sphere measured 0.146% below exact with either.
WORLD_MAP_RESOLUTION = 256


def sh_world_pixels(coefficients=SH_WORLD, size=SH_WORLD_SIZE):
    """(h, w, 3) float64 image: the SH function at each texel centre, row 0 at the bottom."""
    width, height = size
    directions = equirect_directions(width, height).reshape(-1, 3)
    return (sh_basis(directions, 3) @ np.asarray(coefficients, float)).reshape(height, width, 3)


def direct_diffuse_settings(scene, samples, seed=0):
    """Cycles on the CPU at fixed ``samples`` (no adaptive sampling, no denoising), direct light only.

    max_bounces = 0 leaves the DIRECT pass as it is (checked: bit-identical values on a
    sphere) and skips the indirect paths it would discard anyway.
    """
    configure_cycles(scene, samples, seed=seed, max_bounces=0)
    if scene.world is not None:
        scene.world.cycles.sampling_method = 'MANUAL'
        scene.world.cycles.sample_map_resolution = WORLD_MAP_RESOLUTION
    return scene


def cycles_direct_diffuse(scene, obj, name="cycles_direct"):
    """(v, 3) float64 E / pi of every vertex of ``obj``, baked by Cycles with the scene's settings.

    Only ``obj`` is selected; every other visible object of the scene still casts shadows.
    """
    (values,) = bake_vertex_colors(scene, [obj], 'DIFFUSE', name, {'DIRECT'})
    return values[:, :3].astype(np.float64)


def suzanne(scene, levels, name="Suzanne", location=(0.0, 0.0, 1.0), rotation=(-0.35, 0.0, 0.3)):
    """Suzanne (2 units wide, as primitive_monkey_add(size=2)), Catmull-Clark subdivided ``levels``
    times, smooth; placed as benchmarks/bench_scenes.py places it (resting on the ground)."""
    bm = bmesh.new()
    placement = Matrix.Translation(location) @ Euler(rotation, 'XYZ').to_matrix().to_4x4()
    bmesh.ops.create_monkey(bm, matrix=placement)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    if levels:
        modifier = obj.modifiers.new("Subdivision", 'SUBSURF')
        modifier.levels = modifier.render_levels = levels
        evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        subdivided = bpy.data.meshes.new_from_object(evaluated)
        obj.modifiers.clear()
        obj.data = subdivided
        bpy.data.meshes.remove(mesh)
        subdivided.name = name
    obj.data.shade_smooth()
    return obj


def vertex_normals(mesh):
    out = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("normal", out)
    n = out.reshape(-1, 3).astype(np.float64)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def lune_fractions(mesh):
    """(v,) per vertex: the mean over its corner triangles of (1 - n . n_tri) / 2.

    (1 - cos d) / 2 is the cosine-weighted share of the hemisphere about n that lies
    below the plane of a triangle whose normal is d away from n (the hemisphere-light
    formula E = pi L (1 + cos d) / 2); a POINT bake averages the vertex's corners.
    """
    mesh.calc_loop_triangles()
    count = len(mesh.loop_triangles)
    tri_normals = np.empty(count * 3, np.float32)
    mesh.loop_triangles.foreach_get("normal", tri_normals)
    tri_vertices = np.empty(count * 3, np.int32)
    mesh.loop_triangles.foreach_get("vertices", tri_vertices)
    tri_normals = tri_normals.reshape(-1, 3).astype(np.float64)
    tri_vertices = tri_vertices.reshape(-1, 3)
    normals = vertex_normals(mesh)
    cosines = np.einsum("tcj,tj->tc", normals[tri_vertices], tri_normals)
    total = np.zeros(len(mesh.vertices))
    corners = np.zeros(len(mesh.vertices))
    np.add.at(total, tri_vertices.ravel(), ((1.0 - np.clip(cosines, -1.0, 1.0)) / 2.0).ravel())
    np.add.at(corners, tri_vertices.ravel(), 1.0)
    return total / np.maximum(corners, 1.0)


def lune_allowance(mesh, max_radiance):
    """Upper bound of the mean E / pi Cycles' geometric-normal test can lose, per channel (3,).

    At most the lune's share of the brightest radiance the world has, ``max_radiance`` (3,).
    """
    return float(lune_fractions(mesh).mean()) * np.asarray(max_radiance, float)


def compare(ours, oracle):
    """RMS and mean of ours - oracle, both as fractions of the oracle's mean, over every vertex and channel."""
    difference = np.asarray(ours, float) - np.asarray(oracle, float)
    mean = float(np.mean(oracle))
    return {"rms": float(np.sqrt(np.mean(difference ** 2))) / mean, "bias": float(difference.mean()) / mean,
            "max": float(np.abs(difference).max()) / mean, "mean": mean}

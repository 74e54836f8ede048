"""Diffuse bounces the slow, obvious way: one brute-force ray at a time, every back side baked. No bpy use.

The reference for core/bake/bounces.py. The same ray set (the 'fibonacci' sampler's
fixed directions turned by each point's hashed azimuth, as core/bake/transfer.py
traces them), but every ray is intersected on its own with the numpy Möller-Trumbore
reference, the side it hits is decided from the triangle's winding normal here, and
every point's back side is baked (the fast path bakes only the back twins a ray can
reach; both give a back twin the global index g + its point's).
"""

import numpy as np

from ..core.bake.transfer import FixedDirectionTable, bake_transfer, round_to_direction_grid
from ..core.sampling.frames import random_azimuth_frames
from ..raytrace.triangle_scene import TriangleScene
from .brute_force_occluder import BruteForceOccluder


def reference_bounces(vertices, triangles, positions, normals, corner_points, targets, settings, bounces,
                      triangle_albedo):
    """(targets, k, 3) total transfer (direct + ``bounces`` bounces) of the first ``targets`` points.

    vertices (v, 3), triangles (t, 3): the ray scene, world space. positions, normals (g, 3):
    every point of the scene. corner_points (t, 3) int: each triangle corner's point.
    settings : TransferSettings with the 'fibonacci' sampler. triangle_albedo : (t, 3) RGB.
    """
    scene = TriangleScene(vertices, triangles)
    tracer = BruteForceOccluder(scene)
    positions = np.asarray(positions, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    g = positions.shape[0]
    front = bake_transfer(positions, normals, tracer, settings, workers=1)
    back = bake_transfer(positions, -normals, tracer, settings, first_index=g, workers=1)
    sides = [np.repeat(front[:, :, None], 3, axis=2), np.repeat(back[:, :, None], 3, axis=2)]
    total = sides[0][:targets].copy()
    table = FixedDirectionTable(settings.rays, settings.bands)
    world = scene.vertices.astype(np.float64)
    lift = settings.offset_fraction * scene.diagonal
    for _ in range(bounces):
        new_sides = []
        for side, sign in ((0, 1.0), (1, -1.0)):
            gathered = np.zeros_like(sides[0])
            for i in range(g):
                n = sign * normals[i]
                frame = random_azimuth_frames(n[None], settings.seed, np.array([i + side * g]))[0]
                grid_frame = round_to_direction_grid(frame).astype(np.float32)
                origin = ((positions[i] - scene.centre + n * lift) * scene.to_unit).astype(np.float32)
                # One brute-force call per point (all its rays); the rest per ray, in Python.
                directions = (table.grid_directions @ grid_frame.T).astype(np.float32)
                hits = tracer.intersect(np.repeat(origin[None], len(directions), axis=0), directions)
                for direction, t, u, v in zip(directions, hits.triangle, hits.u, hits.v):
                    if t < 0:
                        continue
                    a, b, c = world[triangles[t]]
                    seen_side = 1 if np.dot(direction, np.cross(b - a, c - a)) > 0 else 0
                    u, v = float(u), float(v)
                    corners = corner_points[t]
                    value = ((1 - u - v) * sides[seen_side][corners[0]] + u * sides[seen_side][corners[1]]
                             + v * sides[seen_side][corners[2]])
                    gathered[i] += value * np.asarray(triangle_albedo[t])[None, :] / settings.rays
            new_sides.append(gathered)
        sides = new_sides
        total += sides[0][:targets]
    return total

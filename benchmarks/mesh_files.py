"""Reading the meshes of benchmarks/data without Blender: a tiny OFF reader and vertex normals. No bpy use."""

import numpy as np


def read_off(path):
    """(vertices (v, 3) float64, faces list of index tuples) of an OFF file ('#' comments allowed)."""
    with open(path) as f:
        rows = [line.split("#", 1)[0].split() for line in f]
    rows = [r for r in rows if r]
    if not rows or rows[0][0] != "OFF":
        raise ValueError(f"{path}: not an OFF file")
    counts = rows[0][1:] if len(rows[0]) > 1 else rows[1]
    body = rows[1:] if len(rows[0]) > 1 else rows[2:]
    vertex_count, face_count = int(counts[0]), int(counts[1])
    vertices = np.array([[float(x) for x in r[:3]] for r in body[:vertex_count]])
    faces = [tuple(int(i) for i in r[1:1 + int(r[0])]) for r in body[vertex_count:vertex_count + face_count]]
    if len(vertices) != vertex_count or len(faces) != face_count:
        raise ValueError(f"{path}: expected {vertex_count} vertices and {face_count} faces")
    return vertices, faces


def y_up_to_z_up(vertices):
    """Blender's frame from a Y-up file: (x, y, z) -> (x, -z, y)."""
    v = np.asarray(vertices, dtype=np.float64)
    return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)


def triangulate(faces):
    """(t, 3) int triangles of polygons, fanned from each one's first corner."""
    return np.array([(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)], dtype=np.int64)


def vertex_normals(vertices, triangles):
    """(v, 3) unit area-weighted vertex normals (smooth shading)."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = v[triangles[:, 0]], v[triangles[:, 1]], v[triangles[:, 2]]
    face = np.cross(b - a, c - a)                       # length = twice the area: area weighting
    normals = np.zeros_like(v)
    for corner in range(3):
        np.add.at(normals, triangles[:, corner], face)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)

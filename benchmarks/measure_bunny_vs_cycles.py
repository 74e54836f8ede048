"""Converged AO on a scanned mesh against Cycles' AO vertex bake, by how far a vertex normal departs from its faces.

    .venv/bin/python benchmarks/measure_bunny_vs_cycles.py [--samples 64] [--rays 1024] [--cache C.npz] [--corners]

The Stanford bunny (benchmarks/data/meshes/stanford-bunny_ajacobson.obj, 35,947 vertices) stands on a
plane. Cycles bakes AO into a POINT colour attribute twice (two seeds; the mean is the reference, half the
RMS of their difference its noise); shprt bakes at many rays. Printed: the RMS difference overall (with
Cycles' own noise), and the mean difference at the vertices whose normal is more than 90 degrees from an
adjacent face (the issue: 0.0072 RMS overall at 2 x 1024 spp, shprt 0.044 brighter there). --corners also
emulates Cycles' per-corner horizon on shprt's rays (each corner's own triangle plane; see face_horizon_ao).
Cycles' bakes take about 25 s per 64 samples on two cores; --cache keeps them for another run.
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bpy  # noqa: E402
from bench_bake_vs_cycles_ao import cycles_ao  # noqa: E402
from bench_scenes import import_obj  # noqa: E402
from shprt_addon.blender.bake.bake_job import bake_objects  # noqa: E402
from shprt_addon.blender.scene.attributes import AO_NAME  # noqa: E402
from shprt_addon.blender.scene.bake_inputs import mesh_arrays  # noqa: E402
from shprt_addon.core.bake.transfer import TransferSettings  # noqa: E402

BUNNY = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "meshes", "stanford-bunny_ajacobson.obj")


def departing_vertices(obj, degrees=90.0):
    """(v,) bool: vertices whose normal is more than ``degrees`` from the normal of an adjacent face."""
    arrays = mesh_arrays(obj.data, obj.matrix_world)
    p, t = arrays.positions, arrays.triangles
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    face /= np.maximum(np.linalg.norm(face, axis=1, keepdims=True), 1e-300)
    normals = np.zeros_like(p)
    normals[arrays.corner_vertices] = arrays.corner_normals
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    cosine = np.einsum("tkj,tj->tk", normals[t], face)              # (t, 3): each corner's vertex vs the face
    worst = np.ones(len(p))
    np.minimum.at(worst, t.ravel(), cosine.ravel())
    return worst < np.cos(np.radians(degrees))


def face_horizon_ao(target, occluder, rays, seed=0):
    """(v,) AO as Cycles' vertex bake forms it: each corner traced on its own triangle, rays below that
    triangle's plane dark, the vertex the mean of its corners. Emulated on shprt's rays: a ray's weight is
    the share of the vertex's corner triangles whose plane it leaves above (its visibility times that)."""
    from shprt_addon.core.bake.transfer import _BlockBaker
    arrays, samples = target.arrays, target.samples
    p, t = arrays.positions, arrays.triangles
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    face /= np.maximum(np.linalg.norm(face, axis=1, keepdims=True), 1e-300)
    settings = TransferSettings(rays=rays, seed=seed)
    baker = _BlockBaker(samples.positions, samples.normals, occluder, settings, 0, samples.spacing, samples.inward,
                        samples.face_normals)
    point_of = samples.element_to_point[arrays.corner_vertices] if samples.domain == 'POINT' else None
    owners = samples.element_to_point[t] if samples.domain == 'POINT' else samples.element_to_point[
        arrays.triangle_corners]
    pairs = np.stack([owners.ravel(), np.repeat(np.arange(len(t)), 3)], axis=1)
    pairs = pairs[pairs[:, 0] >= 0]
    order = np.argsort(pairs[:, 0], kind="stable")
    pairs = pairs[order]
    starts = np.searchsorted(pairs[:, 0], np.arange(len(samples.positions) + 1))
    out = np.empty(len(samples.positions))
    block = 256
    for a in range(0, len(out), block):
        b = min(len(out), a + block)
        visible, frames, local = baker.trace(a, b)
        dirs = np.einsum("pij,rj->pri", frames, local)                     # (n, rays, 3) world
        for i in range(a, b):
            faces = face[pairs[starts[i]:starts[i + 1], 1]]
            weight = (dirs[i - a] @ faces.T > 0).mean(axis=1) if len(faces) else 1.0
            out[i] = np.mean(visible[i - a] * weight)
    return samples, out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64, help="Cycles samples per bake (two bakes)")
    parser.add_argument("--corners", action="store_true", help="also emulate Cycles' per-corner horizon")
    parser.add_argument("--rays", type=int, default=1024)
    parser.add_argument("--cache", help="an .npz to keep Cycles' two bakes in (read if it exists)")
    args = parser.parse_args()
    bpy.ops.wm.read_homefile(use_empty=True)
    bunny = import_obj(BUNNY)
    low = np.array([v.co for v in bunny.data.vertices]).min(axis=0)
    size = np.ptp(np.array([v.co for v in bunny.data.vertices]), axis=0).max()
    bpy.ops.mesh.primitive_plane_add(size=4 * size, location=(0.0, 0.0, 0.0))
    bunny.location = (0.0, 0.0, -low[2])
    bpy.context.view_layer.update()
    if args.cache and os.path.exists(args.cache):
        cached = np.load(args.cache)
        a, b, seconds_a, seconds_b = cached["a"], cached["b"], float(cached["seconds"]), 0.0
    else:
        a, seconds_a = cycles_ao(bunny, args.samples, seed=1)
        b, seconds_b = cycles_ao(bunny, args.samples, seed=2)
        if args.cache:
            np.savez(args.cache, a=a, b=b, seconds=seconds_a + seconds_b)
    reference, noise = 0.5 * (a + b), 0.5 * float(np.sqrt(np.mean((a - b) ** 2)))
    horizon = None
    if args.corners:
        from shprt_addon.blender.bake.bake_job import BakeJob
        job = BakeJob([bunny, bpy.data.objects["Plane"]], bpy.context.evaluated_depsgraph_get(),
                      TransferSettings(rays=args.rays))
        samples, horizon_points = face_horizon_ao(job.targets[0], job.occluder, args.rays)
        horizon = horizon_points[samples.element_to_point]
        job.discard()
    bake_objects([bunny, bpy.data.objects["Plane"]], bpy.context.evaluated_depsgraph_get(),
                 TransferSettings(rays=args.rays))
    values = np.empty(len(bunny.data.vertices) * 4, dtype=np.float32)
    bunny.data.color_attributes[AO_NAME].data.foreach_get("color", values)
    ours = values.reshape(-1, 4)[:, 0].astype(np.float64)
    d = ours - reference
    departing = departing_vertices(bunny)
    print(f"bunny: {len(ours)} vertices; Cycles 2 x {args.samples} spp ({seconds_a + seconds_b:.0f} s), "
          f"shprt {args.rays} rays")
    print(f"  RMS shprt - Cycles {np.sqrt(np.mean(d ** 2)):.4f} (Cycles' own noise {noise:.4f}), "
          f"bias {d.mean():+.4f}")
    print(f"  {departing.sum()} vertices with a normal > 90 deg from an adjacent face: mean shprt - Cycles "
          f"{d[departing].mean():+.4f}; the rest {d[~departing].mean():+.4f} "
          f"(RMS without them {np.sqrt(np.mean(d[~departing] ** 2)):.4f})")
    if horizon is None:
        return
    h = horizon - reference
    print(f"  Cycles' corner horizon emulated: RMS {np.sqrt(np.mean(h ** 2)):.4f}, bias {h.mean():+.4f}; at the "
          f"departing vertices {h[departing].mean():+.4f}")


if __name__ == "__main__":
    main()

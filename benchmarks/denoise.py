"""Does `bake --denoise` pay? Noise removed against bias added (docs/NOTES-surface.md).

For a sphere resting on a plane (a contact shadow), Suzanne subdivided twice on a
plane and the Stanford bunny, it bakes the point transfer at 64, 128 and 256 rays,
with and without the neighbour filter (core/bake/denoise.py), and compares the
vertices' AO with a 4096-ray bake of the same points:

- ``ao_rms``: over all traced points (noise, plus what the filter blurs);
- on the sphere's ground, ``contact_bias`` and ``contact_rms``: the mean and RMS AO error
  of the ground points within 0.6 of the contact point (the contact shadow), where a
  filter that blurs would lift the dark ring.

Usage: .venv/bin/python benchmarks/denoise.py [--rays 64,128,256]
"""

import argparse
import os
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

CONTACT_RADIUS = 0.6
REFERENCE_RAYS = 4096
#: (noise scale c, passes) of the filters compared.
FILTER_SWEEP = [(1.0, 2), (0.3, 1), (0.3, 2), (0.15, 2)]


def scene_sphere_on_plane():
    import bpy
    from surface_fit import _ground
    bpy.ops.wm.read_homefile(use_empty=True)
    ground = _ground(6.0, 96)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=1.0, location=(0, 0, 1.0))
    sphere = bpy.context.object
    sphere.data.shade_smooth()
    sphere.name = "Sphere"
    return [sphere, ground]


def scene_suzanne():
    import bpy
    from surface_fit import _suzanne
    suzanne = _suzanne(levels=2)
    suzanne.name = "SuzanneSubdiv2"
    return [suzanne, bpy.data.objects["Ground"]]


def scene_bunny():
    from surface_fit import scene_bunny as bunny
    return bunny()


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rays", default="64,128,256")
    args = parser.parse_args()
    rays_list = [int(r) for r in args.rays.split(",")]
    import bpy
    from shprt_addon.blender.bake.bake_job import BakeJob
    from shprt_addon.core.bake.denoise import denoise_transfer
    from shprt_addon.core.bake.fit_bake import bake_mesh_transfer
    from shprt_addon.core.bake.surface_error import triangle_elements
    from shprt_addon.core.bake.transfer import AO_NORMALISER, TransferSettings

    print("| scene | object | points | rays | filter | AO RMS | contact bias | contact RMS |")
    print("|---|---|---|---|---|---|---|---|")
    for name, build in (("sphere_on_plane", scene_sphere_on_plane), ("suzanne_subdiv2", scene_suzanne),
                        ("bunny", scene_bunny)):
        objects = build()
        job = BakeJob(objects, bpy.context.evaluated_depsgraph_get(), TransferSettings())
        try:
            for target in job.targets:
                samples, mesh = target.samples, target.arrays
                corners = samples.element_to_point[triangle_elements(samples.domain, mesh.triangles,
                                                                     mesh.triangle_corners)]
                reference = bake_mesh_transfer(mesh, samples, job.occluder,
                                               TransferSettings(rays=REFERENCE_RAYS, seed=99)).per_point[:, 0]
                reference = reference / AO_NORMALISER
                contact = np.linalg.norm(samples.positions[:, :2], axis=1) < CONTACT_RADIUS
                contact &= np.abs(samples.positions[:, 2]) < 1e-6         # ground points only
                for rays in rays_list:
                    baked = bake_mesh_transfer(mesh, samples, job.occluder, TransferSettings(rays=rays)).per_point
                    variants = [("none", baked)] + [
                        (f"c={c:g} passes={k}", denoise_transfer(baked, samples.positions, samples.normals, corners,
                                                                 rays, passes=k, noise_scale=c))
                        for c, k in FILTER_SWEEP]
                    for label, values in variants:
                        error = values[:, 0] / AO_NORMALISER - reference
                        bias = f"{error[contact].mean():+.4f}" if np.any(contact) else "-"
                        crms = f"{np.sqrt(np.mean(error[contact] ** 2)):.4f}" if np.any(contact) else "-"
                        print(f"| {name} | {target.name} | {len(reference)} | {rays} | {label} | "
                              f"{np.sqrt(np.mean(error ** 2)):.4f} | {bias} | {crms} |", flush=True)
        finally:
            job.discard()


if __name__ == "__main__":
    main()

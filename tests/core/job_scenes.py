"""A small bake job built with numpy alone (a grid under a floating box): for the job, part and farm tests."""

import dataclasses

import numpy as np

from shprt_addon.core.bake.transfer import TransferSettings
from shprt_addon.core.job.job_file import BakeJobData
from bake_meshes import closed_box, grid


def small_job(rays=32, seed=3, sampler="fibonacci", light=True):
    """BakeJobData: a 9x9-vertex ground grid (POINT) and a box above it as two 'objects'."""
    ground_v, ground_t = grid(size=1.0, n=8)
    box_v, box_t = closed_box(0.3)
    box_v = box_v + [0.1, 0.0, 0.5]
    vertices = np.concatenate([ground_v, box_v])
    triangles = np.concatenate([ground_t, box_t + ground_v.shape[0]])
    box_normals = box_v - box_v.mean(axis=0)
    normals = np.concatenate([np.tile([0.0, 0.0, 1.0], (ground_v.shape[0], 1)),
                              box_normals / np.linalg.norm(box_normals, axis=1, keepdims=True)])
    settings = TransferSettings(bands=3, rays=rays, sampler=sampler, seed=seed)
    ground_map = np.arange(ground_v.shape[0], dtype=np.int64)
    box_map = np.r_[np.arange(box_v.shape[0]), -1].astype(np.int64)       # one element without a point
    objects = [{"name": "Ground", "domain": "POINT", "vertices": ground_v.shape[0], "elements": ground_map.size,
                "points": ground_v.shape[0], "degenerate": 0},
               {"name": "Box", "domain": "POINT", "vertices": box_v.shape[0] + 1, "elements": box_map.size,
                "points": box_v.shape[0], "degenerate": 1}]
    return BakeJobData(
        occluder_vertices=vertices, occluder_triangles=triangles, points=vertices, normals=normals,
        element_to_point=np.concatenate([ground_map, box_map]),
        light=np.arange(27, dtype=np.float64).reshape(9, 3) / 27 if light else np.zeros((0, 3)),
        settings={"transfer": dataclasses.asdict(settings),
                  "compression": {"method": "float", "quantizer": "midrise", "budget": 48,
                                  "objective": "coefficients"},
                  "bake": {"occluders": None, "make_single_user": False, "apply_modifiers": False},
                  "objects": objects, "light_source": "test", "notes": []})

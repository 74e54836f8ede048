"""Per-object presets (core/bake/auto_preset.py: choose_object_presets): each object what it needs, one band count."""

import math

import numpy as np

from shprt_addon.core.bake.auto_preset import RAY_LADDER, choose_object_presets, choose_preset
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from bake_meshes import grid, soup


def test_an_open_object_gets_the_fewest_rays_beside_an_occluded_one_and_bands_are_shared():
    """An open plane far away (exact transfer: no noise) and random points inside a triangle soup (noise),
    under a light with directional bands: the open one gets RAY_LADDER[0] and the shared bands are the
    most either needs on its own."""
    v, t = soup(60, 3)
    far_v, far_t = grid(1.0, 4)
    far_v = far_v + [40.0, 0.0, 0.0]
    occluder = EmbreeOccluder(TriangleScene(np.vstack([v, far_v]), np.vstack([t, far_t + len(v)])))
    rng = np.random.default_rng(2)
    inside = rng.uniform(-1, 1, (300, 3))
    inside_n = rng.normal(size=(300, 3))
    inside_n /= np.linalg.norm(inside_n, axis=1, keepdims=True)
    open_p = np.column_stack([rng.uniform(39.2, 40.8, 200), rng.uniform(-0.8, 0.8, 200), np.zeros(200)])
    open_n = np.tile([0.0, 0.0, 1.0], (200, 1))
    light = rng.normal(size=(25, 3)) * 0.3
    light[0] = 3.0
    lights = {b: light[:b * b] for b in range(1, 6)}
    chosen = choose_object_presets([("open", open_p, open_n), ("inside", inside, inside_n)], occluder, lights, 3.0)
    alone = {name: choose_preset(p, n, occluder, lights, 3.0)
             for name, p, n in (("open", open_p, open_n), ("inside", inside, inside_n))}
    assert chosen["bands"] == max(a["bands"] for a in alone.values())
    assert all(p["bands"] == chosen["bands"] for p in chosen["objects"].values())
    assert chosen["objects"]["open"]["rays"] == RAY_LADDER[0]
    assert chosen["objects"]["inside"]["rays"] > RAY_LADDER[0]
    assert math.isclose(chosen["objects"]["open"]["noise_percent_at_pilot"], 0.0, abs_tol=1e-9)

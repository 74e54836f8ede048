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


def test_the_pilot_traces_with_the_bakes_per_point_geometry(monkeypatch):
    """choose_object_presets hands each object's spacing, inward and face normals to the pilot's
    tracer, subset to the pilot's points, so the pilot lifts and nudges its rays as the bake does."""
    from shprt_addon.core.bake import auto_preset
    seen = []

    def recording_trace(points, normals, occluder, settings, **options):
        seen.append({k: np.asarray(v).copy() for k, v in options.items() if k != "should_cancel"})
        out = np.zeros((len(points), settings.bands ** 2))
        out[:, 0] = 0.886227 * 0.282095 * 2.0            # an open hemisphere's T_0 (any known value)
        return out

    monkeypatch.setattr(auto_preset, "bake_transfer", recording_trace)
    count = 50
    points = np.stack([np.arange(count, dtype=float), np.zeros(count), np.zeros(count)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (count, 1))
    spacing = np.arange(count, dtype=float) + 1.0
    options = {"spacing": spacing, "inward": np.zeros((count, 3)), "face_normals": normals.copy()}
    lights = {b: np.eye(b * b, 3) for b in range(1, 6)}
    auto_preset.choose_object_presets([("plane", points, normals, options)], None, lights, 5.0)
    assert seen and all(set(call) == {"spacing", "inward", "face_normals"} for call in seen)
    # The subset is the pilot's own points: a spacing is its point's x + 1.
    for call in seen:
        assert len(call["spacing"]) == min(auto_preset.PILOT_POINTS, count)
        assert np.all(np.isin(call["spacing"], spacing))

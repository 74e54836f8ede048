"""The automatic preset picks what the scene requires, and the adaptive stop keeps exact vertices exact."""

import math

import numpy as np

from shprt_addon.core.bake.auto_preset import RAY_LADDER, bake_transfer_adaptive, choose_preset
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from bake_meshes import grid, soup


def constant_lights(value=1.0):
    light = np.zeros((25, 3))
    light[0] = value * math.sqrt(4 * math.pi)
    return {b: light[:b * b] for b in range(1, 6)}


def test_an_open_plane_under_a_constant_sky_needs_one_band_and_the_fewest_rays():
    """Nothing occludes (no noise: the estimator is exact) and the light is constant (one band is exact)."""
    v, t = grid(1.0, 4)
    points = np.random.default_rng(0).uniform(-0.9, 0.9, (200, 3))
    points[:, 2] = 0
    normals = np.tile([0.0, 0.0, 1.0], (200, 1))
    preset = choose_preset(points, normals, EmbreeOccluder(TriangleScene(v, t)), constant_lights(), 1.0)
    assert preset["bands"] == 1 and preset["rays"] == RAY_LADDER[0]
    assert preset["noise_percent_at_pilot"] < 1e-9


def occluded_scene():
    """(occluder, points (400, 3), unit normals (400, 3), lights {bands: rows}): a triangle soup seen from
    random points and normals, under a directional light with energy in every band."""
    v, t = soup(60, 3)
    rng = np.random.default_rng(1)
    points = rng.uniform(-1, 1, (400, 3))
    normals = rng.normal(size=(400, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    light = rng.normal(size=(25, 3)) * 0.3
    light[0] = 3.0
    return EmbreeOccluder(TriangleScene(v, t)), points, normals, {b: light[:b * b] for b in range(1, 6)}


def test_a_tighter_target_never_asks_for_less():
    """Rays and bands are monotone in the target on an occluded scene with a directional light."""
    occluder, points, normals, lights = occluded_scene()
    chosen = [choose_preset(points, normals, occluder, lights, target) for target in (20.0, 5.0, 1.0)]
    assert [c["rays"] for c in chosen] == sorted(c["rays"] for c in chosen)
    assert [c["bands"] for c in chosen] == sorted(c["bands"] for c in chosen)


def test_max_bands_caps_the_choice_and_says_what_truncation_it_leaves():
    """An open plane under a light with energy in every band: a tight target wants all five bands; held to
    three (what a texel map carries in glTF) it takes three, and the truncation it leaves is out of reach."""
    v, t = grid(1.0, 4)
    points = np.random.default_rng(0).uniform(-0.9, 0.9, (200, 3))
    points[:, 2] = 0
    normals = np.tile([0.0, 0.0, 1.0], (200, 1))
    light = np.random.default_rng(2).normal(size=(25, 3)) * 0.3
    light[0] = 3.0
    lights = {b: light[:b * b] for b in range(1, 6)}
    occluder = EmbreeOccluder(TriangleScene(v, t))
    free = choose_preset(points, normals, occluder, lights, 0.01)
    held = choose_preset(points, normals, occluder, lights, 0.01, max_bands=3)
    assert free["bands"] == 5 and held["bands"] == 3
    assert any(reason.startswith("truncation") and "at 3 bands" in reason for reason in held["out_of_reach"])


def test_adaptive_stop_is_exact_where_it_stops():
    """An open vertex stops after the first rays with exact transfer, the others go on; fewer rays in all.
    (Its risk, a small occluder the first rays miss, is why it is off by default: docs/NOTES-auto-preset.md.)"""
    v, t = grid(1.0, 4)
    lid = v.copy()
    lid[:, 2] = 0.2
    occluder = EmbreeOccluder(TriangleScene(np.vstack([v, lid + [30, 0, 0]]), np.vstack([t, t + len(v)])))
    points = np.array([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0], [29.0, 0.0, 0.0]])   # open; under the lid; at its edge
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    settings = TransferSettings(rays=256)
    adaptive, traced = bake_transfer_adaptive(points, normals, occluder, settings)
    full = bake_transfer(points, normals, occluder, settings)
    np.testing.assert_allclose(adaptive[0], full[0], atol=1e-12)
    assert traced < 3 * 256


def test_the_pilot_measures_each_method_as_the_bake_packs_it(monkeypatch):
    """The bake packs the chosen method for the shaded error under the bake's light (objective 'shading');
    the pilot measured the automatic methods' coefficient-error allocation instead, a codec the bake never
    made. Every codec the pilot designs now has the bake's objective and light."""
    from shprt_addon.core.codec import compression
    designed = []
    original = compression.CompressionSettings.design

    def recording(self, transfer, light=None):
        designed.append((self.method, self.objective, light is not None))
        return original(self, transfer, light)
    monkeypatch.setattr(compression.CompressionSettings, "design", recording)
    occluder, points, normals, lights = occluded_scene()
    choose_preset(points, normals, occluder, lights, 0.5, bands=3)
    assert any(method == "auto" for method, _, _ in designed)
    assert all(objective == "shading" and lit for _, objective, lit in designed), designed

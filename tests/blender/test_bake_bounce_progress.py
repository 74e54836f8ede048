"""A bake with diffuse bounces moves its progress as the gather's blocks finish (the panel's bar and
the command line's live line), not only at its end: never backwards, ending at every point."""

import pytest

from bake_scenes import bake, grid, uv_sphere
from shprt_addon.core.bake.bounces import BounceSettings

pytestmark = pytest.mark.blender

BOUNCES = 2


def test_progress_moves_through_the_direct_pass_and_every_bounce(scene):
    # 512 rays per point: a block of 131,072 rays holds 256 points, so this scene's ~2,300
    # points of the ray scene take several blocks in every pass.
    ground = grid(scene, "ground", segments=24)
    ball = uv_sphere(scene, "ball", location=(0, 0, 0.6), segments=48, rings=24)
    calls = []
    result = bake([ball, ground], rays=512, bounces=BounceSettings(BOUNCES),
                  progress=lambda done, total: calls.append((done, total)))
    total = sum(o.points for o in result.objects)
    assert {t for _, t in calls} == {total}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[-1] == total
    # Moving within the passes: many distinct values, and some before the first pass's share ends.
    assert len(set(done)) > 3 * (1 + BOUNCES), done
    assert min(done) < total / (1 + BOUNCES)

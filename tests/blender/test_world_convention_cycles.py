"""Blender's world conventions, checked against Cycles itself.

A world of one bright cap lights a probe of six quads facing +X, -X, +Y, -Y, +Z, -Z,
and Cycles bakes DIFFUSE with pass_filter {'DIRECT'}, which is irradiance / pi
(docs/INTERFACE.md). The expected irradiance is computed from the image's texels directly,
E(n) = sum over texels of L * integral over the texel of max(0, n.w) dw: exact for a
piecewise-constant image, which the Environment Texture's Closest interpolation makes
the world. That checks the texel-to-direction convention (equirect, Mapping rotation,
mirror ball) against Cycles. The SH path, project_world and then
``irradiance(light, n) / pi``, must agree with the same exact values within the
truncation error of a cap, computed from the cap's zonal series.

Caps sit at +X, +Y, +Z and an oblique direction with three different non-zero
components; for the oblique cases every mirrored axis, swapped pair of axes and (for
the Mapping) transposed rotation or other Euler order is shown to miss the bake by
many tolerances, so a wrong convention cannot pass.
"""

import itertools
import math

import numpy as np
import pytest
from mathutils import Euler

import world_scenes as ws
from shprt_addon.blender.scene.world_reader import project_world
from shprt_addon.core.sh.convolution import irradiance

pytestmark = pytest.mark.blender

EQUIRECT_SIZE = (64, 32)
MIRROR_BALL_SIZE = 64
CAP_DEG = 30.0
#: Radiance of the cap: E/pi facing it is RADIANCE sin^2(30 deg) = 1, a unit peak.
RADIANCE = 4.0
OBLIQUE = (0.8, -0.48, 0.36)          # unit length; |x|, |y|, |z| far apart
ROTATION_DEG = (30.0, 20.0, 50.0)     # all three Euler angles non-zero

#: |bake - exact| allowed, in units of E/pi (the peak is 1). 64 samples: over 3 seeds
#: and the 6 cases the largest difference measured was 0.0045 (0.0009 at 4096
#: samples, so it is noise, not bias); twice that, rounded up.
CYCLES_NOISE = 0.01
#: The cap is made of whole texels; its truncation error measured up to 1.16 times
#: that of the smooth cap of the same angle (5 bands; below 1 for 3 bands).
PIXELATED_CAP_MARGIN = 1.3
#: A wrong convention must miss the bake by at least this many CYCLES_NOISE.
DISCRIMINATION = 5.0


def bake_probe(scene):
    ws.cycles_scene(scene, samples=64)
    return ws.bake_direct_diffuse(scene, ws.six_quads(scene))


def sh_irradiance_over_pi(scene, bands):
    light = project_world(scene, bands)
    assert light.method == 'image', light.notes
    return irradiance(light.coefficients, ws.FACE_NORMALS) / math.pi


def check_sh_path(scene, exact):
    """3- and 5-band SH irradiance from project_world versus the exact irradiance."""
    for bands in (3, 5):
        bound = PIXELATED_CAP_MARGIN * ws.cap_truncation_error(CAP_DEG, RADIANCE, bands) / math.pi
        error = np.abs(sh_irradiance_over_pi(scene, bands) - exact).max()
        assert error < bound, f"{bands} bands: |SH - exact| = {error:.5f}, truncation bound {bound:.5f}"


def mirrors_and_swaps():
    """Every reflection of one axis and every swap of two axes, as 3x3 matrices."""
    out = {}
    for axis, name in enumerate("xyz"):
        m = np.eye(3)
        m[axis, axis] = -1
        out[f"mirror {name}"] = m
    for a, b in itertools.combinations(range(3), 2):
        m = np.eye(3)
        m[[a, b]] = m[[b, a]]
        out[f"swap {'xyz'[a]}{'xyz'[b]}"] = m
    return out


def assert_discriminates(baked, wrong_answers):
    for label, wrong in wrong_answers.items():
        miss = np.abs(wrong - baked).max()
        assert miss > DISCRIMINATION * CYCLES_NOISE, f"{label} would pass too: it misses by only {miss:.4f}"


@pytest.mark.parametrize("centre", [(1, 0, 0), (0, 1, 0), (0, 0, 1), OBLIQUE],
                         ids=["+X", "+Y", "+Z", "oblique"])
def test_equirect_cap_bakes_as_its_texels_predict(scene, centre):
    """Cycles' bake of an equirect cap equals the exact texel integral, and the SH path follows."""
    pixels = ws.equirect_cap(*EQUIRECT_SIZE, centre, CAP_DEG, RADIANCE)
    ws.environment_world(scene, ws.float_image("cap", pixels))
    baked = bake_probe(scene)
    exact = ws.equirect_irradiance(pixels, ws.FACE_NORMALS) / math.pi
    assert np.abs(baked - exact).max() < CYCLES_NOISE, np.c_[baked[:, 0], exact[:, 0]]
    # The face looking at the cap is the brightest; the one opposite gets nothing.
    facing = int(np.argmax(ws.FACE_NORMALS @ np.asarray(centre, float)))
    assert np.argmax(baked[:, 0]) == facing
    check_sh_path(scene, exact)
    if centre == OBLIQUE:
        assert_discriminates(baked, {label: ws.equirect_irradiance(pixels, ws.FACE_NORMALS @ m.T) / math.pi
                                     for label, m in mirrors_and_swaps().items()})


def test_mapping_rotation_bakes_as_predicted(scene):
    """A POINT Mapping rotation (30, 20, 50) deg looks the texture up at R d, R = Euler XYZ.

    A texture feature at f then lights world direction R^T f, so E_world(n) = E_texture(R n).
    The SH path (which turns the coefficients by R^T) must agree as well.
    """
    pixels = ws.equirect_cap(*EQUIRECT_SIZE, OBLIQUE, CAP_DEG, RADIANCE)
    ws.environment_world(scene, ws.float_image("cap", pixels), rotation_deg=ROTATION_DEG, mapping_type='POINT')
    baked = bake_probe(scene)
    r = np.array(Euler([math.radians(a) for a in ROTATION_DEG], 'XYZ').to_matrix())
    assert np.allclose(r, ws.euler_xyz_matrix(ROTATION_DEG))

    def exact_for(lookup):
        return ws.equirect_irradiance(pixels, ws.FACE_NORMALS @ lookup.T) / math.pi

    exact = exact_for(r)
    assert np.abs(baked - exact).max() < CYCLES_NOISE, np.c_[baked[:, 0], exact[:, 0]]
    check_sh_path(scene, exact)
    wrong = {"R^T instead of R": exact_for(r.T), "no rotation": exact_for(np.eye(3))}
    for order in ("XZY", "YXZ", "YZX", "ZXY", "ZYX"):
        wrong[f"Euler order {order}"] = exact_for(
            np.array(Euler([math.radians(a) for a in ROTATION_DEG], order).to_matrix()))
    assert_discriminates(baked, wrong)


def test_mirror_ball_cap_bakes_as_its_texels_predict(scene):
    """A MIRROR_BALL image (seen from -Y) bakes as its texels' directions predict."""
    pixels = ws.mirror_ball_cap(MIRROR_BALL_SIZE, OBLIQUE, CAP_DEG, RADIANCE)
    ws.environment_world(scene, ws.float_image("ball", pixels), projection='MIRROR_BALL')
    baked = bake_probe(scene)
    exact = ws.mirror_ball_irradiance(pixels, ws.FACE_NORMALS) / math.pi
    assert np.abs(baked - exact).max() < CYCLES_NOISE, np.c_[baked[:, 0], exact[:, 0]]
    check_sh_path(scene, exact)
    assert_discriminates(baked, {label: ws.mirror_ball_irradiance(pixels, ws.FACE_NORMALS @ m.T) / math.pi
                                 for label, m in mirrors_and_swaps().items()})


def test_two_texel_world_lights_the_two_y_halves(scene):
    """A 2x1 image: column 0 is the +Y hemisphere (u < .5), column 1 the -Y one.

    Facing +Y sees only column 0's radiance a: E/pi = a; facing -Y sees b; the four
    side faces see half of each: (a + b) / 2. The SH path is exact here at 3 bands:
    L00 = sqrt(pi)(a + b), L1-1 = Y1 pi (a - b), the rest 0 (a hemisphere's moments).
    """
    a, b = 0.75, 0.25
    pixels = np.array([[[a, a, a], [b, b, b]]])
    ws.environment_world(scene, ws.float_image("halves", pixels))
    baked = bake_probe(scene)
    expected = np.array([(a + b) / 2, (a + b) / 2, a, b, (a + b) / 2, (a + b) / 2])
    assert np.abs(baked[:, 0] - expected).max() < CYCLES_NOISE, baked[:, 0]
    coefficients = project_world(scene, 3).coefficients
    known = np.zeros(9)
    known[0] = math.sqrt(math.pi) * (a + b)
    known[1] = math.sqrt(3 / (4 * math.pi)) * math.pi * (a - b)
    np.testing.assert_allclose(coefficients[:, 0], known, atol=1e-12)

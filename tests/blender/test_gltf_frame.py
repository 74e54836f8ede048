"""glTF's frame: transfer and light in the file are the .blend's, turned by glTF's Y-up rotation.

docs/INTERFACE.md: glTF (x, y, z) = Blender (x, z, -y), and the export converts transfer
and light by an SH rotation so that a consumer's dot product is right. The inverse
rotation used here is gltf_files.gltf_to_blender_sh_matrix: a least-squares fit
with the SH basis written out from its closed forms, not shprt's sh_rotation.
"""

import math

import numpy as np
import pytest

from gltf_files import (BLENDER_TO_GLTF, METHODS, SCENE_OBJECTS, Glb, glb_mesh_data, gltf_to_blender_sh_matrix,
                        match_elements, sh_basis_9)
from shprt_addon.core.sh.rotation import sh_rotation_matrix

pytestmark = pytest.mark.blender

#: The glb holds float32 roundings of the rotated transfer (half an ulp of |T| <= 2.1
#: is 1.3e-7 per coefficient); turning back is norm-preserving within each band, so
#: a band's error vector keeps that size: at most sqrt(5) x 1.3e-7 = 3e-7.
FRAME_ATOL = 3e-7
#: The light goes through JSON as full float64 (repr round-trips), and through two
#: rotations in float64: a few ulps of coefficients of size <= 4.
LIGHT_ATOL = 1e-12
#: Irradiance sum_k L_k T_k with the float32 glb transfer: each term's rounding is
#: below 2^-24 of |L_k T_k|, so relative to sum_k |L_k| |T_k| the sums agree to ~1e-7.
IRRADIANCE_RTOL = 2e-7
#: The fitted inverse rotation against shprt's rotation: both are exact up to the
#: fit's rounding (least squares on 64 directions, condition < 3).
ROTATION_ATOL = 1e-12
#: An unoccluded point's transfer is A_l Y_lm(n) exactly for the cosine-weighted
#: estimator (test_bake_interface.py), stored in float32 and rotated in float64.
OPEN_ATOL = 1e-6


def test_fitted_inverse_undoes_shprts_rotation():
    """The independent glTF -> Blender SH matrix is the inverse of shprt's Blender -> glTF rotation."""
    m = gltf_to_blender_sh_matrix()
    assert np.allclose(m @ sh_rotation_matrix(BLENDER_TO_GLTF, 3), np.eye(9), rtol=0, atol=ROTATION_ATOL)


@pytest.mark.parametrize("method", METHODS)
def test_transfer_turned_back_equals_the_blend(exports, sides, method):
    """_SHPRT_T* of every glb vertex, turned back to Blender's frame, equals SHPRT_T* of the Blender element
    it came from to float32 rounding; and the scene's extras light turned back equals scene.shprt's light."""
    glb = Glb(exports[method]["glb"])
    m = gltf_to_blender_sh_matrix()
    worst = 0.0
    for name in SCENE_OBJECTS:
        data = glb_mesh_data(glb, name)
        elements = sides[method]["objects"][name]
        match = match_elements(data["positions"], data["normals"], elements)
        back = data["transfer"].astype(np.float64) @ m.T
        difference = np.abs(back - elements["transfer"][match])
        worst = max(worst, float(difference.max()))
        assert difference.max() <= FRAME_ATOL, (name, difference.max())
    assert np.allclose(m @ glb.scene_light(), sides[method]["light"], rtol=0, atol=LIGHT_ATOL)
    print(method, f"largest difference after turning back: {worst:.3g}")


def test_glb_light_and_transfer_give_the_blender_irradiance(exports, sides):
    """E = sum_k L_k T_k per colour channel from the file alone (scenes[0].extras light, _SHPRT_T*) equals the
    Blender-side E (scene.shprt light, SHPRT_T*) at every vertex of every mesh."""
    glb = Glb(exports["float"]["glb"])
    light_gltf, light_blender = glb.scene_light(), sides["float"]["light"]
    assert not np.allclose(light_gltf, light_blender), "the rotation should change the courtyard's light"
    for name in SCENE_OBJECTS:
        data = glb_mesh_data(glb, name)
        elements = sides["float"]["objects"][name]
        match = match_elements(data["positions"], data["normals"], elements)
        t_glb = data["transfer"].astype(np.float64)
        t_blender = elements["transfer"][match].astype(np.float64)
        e_glb, e_blender = t_glb @ light_gltf, t_blender @ light_blender
        scale = np.abs(t_blender) @ np.abs(light_blender)
        assert np.all(np.abs(e_glb - e_blender) <= IRRADIANCE_RTOL * scale), (name, np.abs(e_glb - e_blender).max())


def test_top_of_the_ball_faces_gltf_plus_y(exports):
    """Nothing occludes the ball's top vertex (Blender +Z, glTF +Y), so its glb transfer is A_l Y_lm((0, 1, 0))
    in glTF's own frame: T1 (y) = 2 pi / 3 * 0.488603, T2 (z) = T3 (x) = 0, T6 = -pi / 4 * 0.315392 ..."""
    glb = Glb(exports["float"]["glb"])
    data = glb_mesh_data(glb, "ball")
    top = int(np.argmax(data["positions"][:, 1]))
    assert np.allclose(data["normals"][top], [0, 1, 0], atol=1e-6)
    band_factors = np.array([math.pi] + [2 * math.pi / 3] * 3 + [math.pi / 4] * 5)
    expected = band_factors * sh_basis_9(np.array([[0.0, 1.0, 0.0]]))[0]
    assert np.allclose(data["transfer"][top], expected, rtol=0, atol=OPEN_ATOL), (data["transfer"][top], expected)

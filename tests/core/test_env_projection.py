"""Projection of environment images to SH: known answers, the texel measure, bad input."""

import math
import tracemalloc

import numpy as np
import pytest

from shprt_addon.core.env.projection import (ImageDataError, project_equirect, project_samples)
from shprt_addon.core.env.equirect import (direction_to_equirect_uv, equirect_directions,
                                       equirect_texel_solid_angles)
from shprt_addon.core.env.mirror_ball import mirror_ball_directions, mirror_ball_texel_solid_angles
from shprt_addon.core.sh.basis import sh_basis
from shprt_addon.core.sh.rotation import rotate_sh
from shprt_addon.reference.env_projection_reference import project_equirect_by_texel_quadrature
from shprt_addon.reference.equirect_reference import equirect_texel_solid_angles_midpoint

SQRT_4PI = math.sqrt(4 * math.pi)
#: Sums of a few thousand float64 terms of size O(1).
ROUNDING = 1e-12


def sh_environment(coefficients, width, height):
    """(height, width, 3) image whose texel centres sample the SH function exactly."""
    bands = int(round(math.sqrt(coefficients.shape[0])))
    dirs = equirect_directions(width, height).reshape(-1, 3)
    return (sh_basis(dirs, bands) @ coefficients).reshape(height, width, 3)


def second_order_tolerance(coefficients, height):
    """The bound on projecting texel-centre samples of a band-limited function.

    Reading the image as piecewise constant replaces f by its texel-centre value,
    an error whose integral against Y is second order in the texel size: |error| <=
    C (pi / H)^2 max|c|, with C = 1 measured with margin 2-4x over 1-5 bands.
    """
    return (math.pi / height) ** 2 * np.abs(coefficients).max()


@pytest.mark.parametrize("bands", [1, 3, 5])
@pytest.mark.parametrize("size", [(128, 64), (512, 256)])
def test_environment_from_coefficients_projects_back(bands, size):
    c = np.random.default_rng(bands).normal(size=(bands * bands, 3))
    got = project_equirect(sh_environment(c, *size), bands, clamp_negative=False).coefficients
    assert np.abs(got - c).max() < second_order_tolerance(c, size[1])


def test_projection_error_is_second_order():
    """Doubling the resolution divides the error by about 4 (between 3.5 and 4.5)."""
    c = np.random.default_rng(7).normal(size=(9, 3))
    errors = [np.abs(project_equirect(sh_environment(c, 2 * h, h), 3, clamp_negative=False)
                     .coefficients - c).max() for h in (32, 64, 128)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.5 < r < 4.5 for r in ratios), ratios


@pytest.mark.parametrize("size", [(1, 1), (2, 1), (3, 7), (1024, 512)])
def test_constant_environment_is_exact_at_any_size(size):
    """The texel integrals of Y_lm, m != 0 or l > 0, cancel exactly over full rows and columns."""
    image = np.full((size[1], size[0], 3), 2.0)
    c = project_equirect(image, 5).coefficients
    assert c[0] == pytest.approx([2.0 * SQRT_4PI] * 3, rel=ROUNDING)
    assert np.abs(c[1:]).max() < 1e-12


def test_one_bright_texel_matches_per_texel_quadrature():
    """Fast separable path equals the slow per-texel Gauss quadrature, and the sun's centre."""
    w, h = 64, 32
    image = np.zeros((h, w, 3))
    image[20, 10] = [1e5, 2e5, 3e5]
    fast = project_equirect(image, 5).coefficients
    slow = project_equirect_by_texel_quadrature(image, 5)
    np.testing.assert_allclose(fast, slow, rtol=1e-11, atol=1e-9)
    # The texel-centre rule (Ko & Ko's) is close to the exact texel integral:
    centre = equirect_directions(w, h)[20, 10][None]
    omega = equirect_texel_solid_angles(w, h)[20]
    point = sh_basis(centre, 5)[0][:, None] * omega * image[20, 10][None, :]
    assert np.abs(point - fast).max() < 0.05 * np.abs(fast).max()


def test_rolled_image_equals_rotation_about_z():
    """Rolling k columns is a rotation by -2 pi k / W about Z: exact for piecewise-constant texels."""
    w, h, k = 64, 32, 5
    image = np.random.default_rng(3).random((h, w, 3))
    a = -2 * math.pi * k / w
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rolled = project_equirect(np.roll(image, k, axis=1), 5).coefficients
    turned = rotate_sh(project_equirect(image, 5).coefficients, rz)
    np.testing.assert_allclose(rolled, turned, atol=1e-12)


def test_rotate_then_project_equals_project_then_rotate():
    rng = np.random.default_rng(11)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    c = rng.normal(size=(9, 3))
    w, h = 512, 256
    dirs = equirect_directions(w, h).reshape(-1, 3)
    turned_image = (sh_basis(dirs @ q, 3) @ c).reshape(h, w, 3)   # f(R^T d)
    projected = project_equirect(turned_image, 3, clamp_negative=False).coefficients
    assert np.abs(projected - rotate_sh(c, q)).max() < second_order_tolerance(c, h)


def test_negative_texels_are_clamped_and_counted():
    image = np.ones((4, 8, 3))
    image[0, 0, 0] = -1e-4
    image[3, 7] = -2.0
    result = project_equirect(image, 3)
    assert result.negative_texels == 4
    keep = project_equirect(image, 3, clamp_negative=False)
    assert keep.coefficients[0, 1] < result.coefficients[0, 1]


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_texels_are_refused_by_name(bad):
    image = np.ones((4, 8, 4), np.float32)
    image[2, 3, 1] = bad
    with pytest.raises(ImageDataError, match=r"^sky\.exr: 1 texel channel\(s\) are NaN or Inf"):
        project_equirect(image, 3, name="sky.exr")


@pytest.mark.parametrize("shape", [(0, 4, 3), (4, 4, 2), (4,)])
def test_bad_shapes_are_refused(shape):
    with pytest.raises(ImageDataError):
        project_equirect(np.ones(shape), 3)


def test_grey_and_rgba_images():
    grey = project_equirect(np.full((8, 16, 1), 3.0), 2).coefficients
    rgba = project_equirect(np.dstack([np.full((8, 16, 3), 3.0), np.zeros((8, 16, 1))]), 2).coefficients
    np.testing.assert_allclose(grey, rgba, atol=ROUNDING)


def test_midpoint_solid_angle_error_is_sinc():
    """Ko & Ko's centre-Jacobian weight differs from the exact one by 1 - sinc(pi / 2H) in every row."""
    for h in (1, 4, 512):
        exact = equirect_texel_solid_angles(2 * h, h)
        midpoint = equirect_texel_solid_angles_midpoint(2 * h, h)
        half = math.pi / (2 * h)
        np.testing.assert_allclose(exact / midpoint, math.sin(half) / half, rtol=1e-12)


def test_equirect_uv_inverts_directions():
    w, h = 32, 16
    uv = direction_to_equirect_uv(equirect_directions(w, h).reshape(-1, 3)).reshape(h, w, 2)
    np.testing.assert_allclose(uv[..., 0], ((np.arange(w) + 0.5) / w)[None, :].repeat(h, 0), atol=1e-12)
    np.testing.assert_allclose(uv[..., 1], ((np.arange(h) + 0.5) / h)[:, None].repeat(w, 1), atol=1e-12)
    # u = .5 is +X, u = .25 is +Y, top row is +Z (docs/NOTES-blender.md).
    np.testing.assert_allclose(direction_to_equirect_uv([[1, 0, 0], [0, 1, 0]]), [[.5, .5], [.25, .5]])


def test_mirror_ball_measure_and_known_answer():
    """Texel solid angles sum to 4 pi; a ball image of an SH function projects back (first order)."""
    for size in (1, 3, 256):
        assert mirror_ball_texel_solid_angles(size, size).sum() == pytest.approx(4 * math.pi, rel=1e-12)
    dirs = mirror_ball_directions(512, 512)
    assert np.allclose(dirs[256, 256], [0, -1, 0], atol=1e-2)
    c = np.random.default_rng(5).normal(size=(9, 3))
    values = sh_basis(dirs.reshape(-1, 3), 3) @ c
    got = project_samples(values, dirs.reshape(-1, 3), mirror_ball_texel_solid_angles(512, 512).ravel(), 3)
    # The rim compresses the back hemisphere into thin texels: centre sampling is
    # first order there, 2 / 512 of the largest coefficient bounds it.
    assert np.abs(got - c).max() < 2 / 512 * np.abs(c).max() * 4


def test_memory_stays_bounded():
    """A 4096 x 2048 float32 map (128 MB) projects with under 64 MB of extra allocations."""
    image = np.ones((2048, 4096, 4), np.float32)
    tracemalloc.start()
    project_equirect(image, 3)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 64 * 2**20, peak

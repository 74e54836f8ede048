"""Irradiance convolution, deringing windows and the light's range check."""

import math

import numpy as np
import pytest

from shprt_addon.core.env.projection import project_equirect
from shprt_addon.core.sh.basis import sh_basis
from shprt_addon.core.codec.metrics import negative_irradiance_share
from shprt_addon.core.sh.convolution import (apply_window, clamped_cosine_band_factor,
                                             clamped_cosine_coefficients, irradiance, irradiance_range,
                                             widest_nonnegative_width, window_factors)
from shprt_addon.core.sh.rotation import rotate_sh, sh_rotation_matrix
from shprt_addon.reference.sh_rotation_reference import sh_rotation_matrix_by_quadrature
from shprt_addon.reference.window_reference import scan_nonnegative_width
from shprt_addon.core.sh.quadrature import fibonacci_sphere, gauss_sphere_quadrature


def test_band_factors_closed_forms():
    """A_0 = pi, A_1 = 2pi/3, A_2 = pi/4, A_3 = 0, A_4 = -pi/24 (Ramamoorthi and Hanrahan 2001)."""
    expected = [math.pi, 2 * math.pi / 3, math.pi / 4, 0.0, -math.pi / 24, 0.0]
    assert [clamped_cosine_band_factor(l) for l in range(6)] == pytest.approx(expected, abs=1e-15)


def test_clamped_cosine_projection_by_quadrature():
    """Projecting max(0, n.w) numerically gives A_l Y_lm(n); the kink limits a 400-degree rule to ~1e-5."""
    n = np.array([[0.36, -0.48, 0.8]])
    dirs, weights = gauss_sphere_quadrature(400)
    numeric = (sh_basis(dirs, 5) * weights[:, None]).T @ np.maximum(dirs @ n[0], 0.0)
    np.testing.assert_allclose(numeric, clamped_cosine_coefficients(n, 5)[0], atol=2e-5)


def test_constant_light_gives_pi_times_radiance():
    c = np.zeros((9, 3))
    c[0] = np.array([1.0, 2.0, 0.5]) * math.sqrt(4 * math.pi)
    e = irradiance(c, fibonacci_sphere(50))
    np.testing.assert_allclose(e, np.tile([math.pi, 2 * math.pi, 0.5 * math.pi], (50, 1)), rtol=1e-12)
    r = irradiance_range(c)
    assert not r["negative"] and r["contrast"] == pytest.approx(0.0, abs=1e-12)


def test_window_values():
    """Hanning and Lanczos with width w = bands + 1 = 4 at l = 1, 2; 'none' is all ones."""
    h = window_factors(3, "hanning")
    assert h[[0, 1, 4]] == pytest.approx([1.0, (1 + math.cos(math.pi / 4)) / 2, 0.5])
    z = window_factors(3, "lanczos")
    assert z[[0, 1, 4]] == pytest.approx([1.0, math.sin(math.pi / 4) / (math.pi / 4), math.sin(math.pi / 2) / (math.pi / 2)])
    assert np.all(window_factors(5, "none") == 1.0)
    with pytest.raises(ValueError, match="window"):
        window_factors(3, "kaiser")


def test_bright_sun_rings_and_windows_trade_ringing_for_contrast():
    """A 1e5 sun over a dark sky: 3-band irradiance goes negative (about -3.7% of its peak);
    Hanning and Lanczos make the dip shallower relative to the peak, and cost contrast."""
    sky = np.full((64, 128, 3), 0.05)
    sky[50:52, 30:32] = 1e5
    light = project_equirect(sky, 3).coefficients
    raw = irradiance_range(light)
    assert raw["negative"] and raw["min_luminance"] / raw["max_luminance"] < -0.03
    for window in ("hanning", "lanczos"):
        windowed = irradiance_range(light, window)
        assert windowed["min_luminance"] / windowed["max_luminance"] > raw["min_luminance"] / raw["max_luminance"]
        assert windowed["contrast"] < raw["contrast"]
    # The reported direction of the minimum really is where the irradiance is lowest.
    lowest = irradiance(light, np.array([raw["min_direction"]])) @ [0.2126, 0.7152, 0.0722]
    assert lowest[0] == pytest.approx(raw["min_luminance"])


def test_window_commutes_with_rotation():
    """Windows act per band and rotations mix only within a band, so the order does not matter."""
    q, _ = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    c = np.random.default_rng(2).normal(size=(25, 3))
    np.testing.assert_allclose(apply_window(rotate_sh(c, q), "hanning"), rotate_sh(apply_window(c, "hanning"), q),
                               atol=1e-12)


@pytest.mark.parametrize("bands", [1, 2, 3, 4, 5])
def test_rotation_fit_equals_quadrature_and_is_orthogonal(bands):
    q, _ = np.linalg.qr(np.random.default_rng(bands).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    m = sh_rotation_matrix(q, bands)
    np.testing.assert_allclose(m, sh_rotation_matrix_by_quadrature(q, bands), atol=1e-12)
    np.testing.assert_allclose(m @ m.T, np.eye(bands * bands), atol=1e-12)


def test_rotation_moves_a_feature_to_r_d():
    """The SH of the basis at d0, rotated by R, is the SH of the basis at R d0."""
    q, _ = np.linalg.qr(np.random.default_rng(9).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    d0 = np.array([[0.6, 0.0, 0.8]])
    np.testing.assert_allclose(rotate_sh(sh_basis(d0, 4)[0], q), sh_basis(d0 @ q.T, 4)[0], atol=1e-12)


def test_rotation_refuses_reflections_and_bad_shapes():
    with pytest.raises(ValueError, match="rotation"):
        sh_rotation_matrix(np.diag([1.0, 1.0, -1.0]), 3)
    with pytest.raises(ValueError, match="3x3"):
        sh_rotation_matrix(np.eye(4), 3)


# --------------------------------------------------------------------------- the automatic window

def _sun_light_and_shadowed_transfers(seed=3):
    """A 3-band light of a small sun plus a dim sky, and shadowed transfers of points that see a random
    part of the sky: T_k = (pi / N) sum over visible rays of Y_k (cosine-weighted rays, as the bake)."""
    rng = np.random.default_rng(seed)
    sun = np.array([[0.3, 0.2, 0.93]]) / np.linalg.norm([0.3, 0.2, 0.93])
    light = np.outer(sh_basis(sun, 3)[0], [40.0, 36.0, 30.0])
    light[0] += 0.4 * 2 * math.sqrt(math.pi)
    dirs = fibonacci_sphere(256)
    transfers = []
    for _ in range(200):
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        cosine = dirs @ normal
        visible = (cosine > 0) & (rng.random(dirs.shape[0]) < rng.uniform(0.1, 1.0))
        transfers.append(4 * math.pi / dirs.shape[0] * (sh_basis(dirs[visible], 3) * cosine[visible, None]).sum(0))
    return np.array(transfers), light


def test_auto_window_is_the_widest_non_negative_width_and_matches_the_scan():
    """On shadowed points under a sun the unwindowed light shades some point negative (so the test can
    fail); the bisected width shades none negative, a width 1% wider does, and the slow scan of 2000
    widths agrees within its spacing (8 x bands / 2000 = 0.012)."""
    transfers, light = _sun_light_and_shadowed_transfers()
    assert negative_irradiance_share(transfers, light) > 0
    width = widest_nonnegative_width(transfers, light)
    assert negative_irradiance_share(transfers, apply_window(light, "hanning", width)) == 0.0
    assert negative_irradiance_share(transfers, apply_window(light, "hanning", width * 1.01)) > 0
    assert scan_nonnegative_width(transfers, light) == pytest.approx(width, abs=0.012)


def test_auto_window_leaves_out_points_no_window_can_help():
    """A point with T_0 < 0 (a least-squares fit can give one) is negative under any window, the DC term
    alone included: the search leaves it out and keeps the others' width (it fell to width 1, the DC
    term only, for every point); the slow scan agrees."""
    transfers, light = _sun_light_and_shadowed_transfers()
    width = widest_nonnegative_width(transfers, light)
    hopeless = np.zeros((1, transfers.shape[1]))
    hopeless[0, 0] = -1e-3
    with_it = np.concatenate([transfers, hopeless])
    assert width > 1.5 and widest_nonnegative_width(with_it, light) == width
    assert scan_nonnegative_width(with_it, light) == pytest.approx(width, abs=0.012)
    assert widest_nonnegative_width(hopeless, light) is None           # nothing a window can help


def test_auto_window_is_none_when_nothing_rings():
    """A light that shades every point non-negatively needs no window: None."""
    transfers, light = _sun_light_and_shadowed_transfers()
    flat = np.zeros_like(light)
    flat[0] = light[0]
    assert widest_nonnegative_width(transfers, flat) is None

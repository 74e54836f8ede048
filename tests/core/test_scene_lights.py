"""Scene lights as SH light (core/lights): each type against the slow, obvious reference,
the closed forms and limits they must meet, and the extremes the issue names."""

import math

import numpy as np
import pytest

from shprt_addon.core.lights.caps import cap_zonal, cap_zonal_closed_form, zonal_towards
from shprt_addon.core.lights.sources import LightSource, angle_from_distant, project_light_source
from shprt_addon.core.sh.basis import sh_basis
from shprt_addon.core.sh.convolution import clamped_cosine_coefficients
from shprt_addon.core.sh.rotation import rotate_sh
from shprt_addon.reference.light_projection_reference import light_projection_by_midpoints

#: The reference's midpoint rule meets the light's outline with O(1/n) error; at n = 1200
#: per side it was measured below 1.5e-3 of the DC coefficient for every case here (and it
#: halves when n doubles, while the fast path stays put), so 4e-3 can only fail on a real
#: disagreement of the two.
MIDPOINT_TOLERANCE = 4e-3
MIDPOINT_N = 1200
#: Exact identities in double precision (closed forms, limits taken in closed form).
ROUNDING = 1e-10
CENTRE = np.array([0.2, -0.1, 0.3])


def rotation(axis, angle):
    """(3, 3) rotation by ``angle`` radians about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def matrix(rot, position):
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, position
    return m


def light(kind, rot=np.eye(3), position=(0, 0, 0), strength=(1.0, 1.0, 1.0), **settings):
    return LightSource(f"test {kind}", kind, strength, matrix(rot, position), **settings)


#: The scaled spots' object scale (x, y, z): every axis different, so the cone is elliptical
#: and its axis stretched.
SCALED_SPOT = np.diag([1.6, 0.7, 1.2])

CASES = {
    "sun 20 deg": (light("SUN", rotation([1, 1, 0], 0.7), angle=math.radians(20)), "sun"),
    "point sphere": (light("POINT", position=(1, 2, 2), radius=0.8, soft_falloff=False), "local"),
    "point soft falloff": (light("POINT", position=(1, 2, 2), radius=0.8), "local"),
    "spot edge across the light": (light("SPOT", rotation([1, 0, 0], math.radians(-72)), (0.2, 2, 0.3),
                                         radius=1.2, spot_size=math.radians(40), spot_blend=0.3), "local"),
    "spot hard edge": (light("SPOT", rotation([1, 0, 0], math.radians(-72)), (0.2, 2, 0.3), radius=1.2,
                             spot_size=math.radians(40), spot_blend=0.0, soft_falloff=False), "local"),
    # Under a non-uniform scale the cone is elliptical (the spot's own frame, as in Cycles): its
    # edges cross the light along curves the quadrature must split at (SCALED_SPOT checks that
    # they do cross it).
    "spot scaled, edge across the light": (light("SPOT", rotation([1, 0, 0], math.radians(-72)) @ SCALED_SPOT,
                                                 (0.2, 2, 0.3), radius=1.2, spot_size=math.radians(40),
                                                 spot_blend=0.3), "local"),
    "spot scaled, hard edge": (light("SPOT", rotation([1, 0, 0], math.radians(-72)) @ SCALED_SPOT, (0.2, 2, 0.3),
                                     radius=1.2, spot_size=math.radians(40), spot_blend=0.0,
                                     soft_falloff=False), "local"),
    "area rectangle": (light("AREA", rotation([1, 0.3, 0], 0.4), (0.5, 0.3, 2), shape="RECTANGLE",
                             size=2, size_y=1), "area"),
    "area ellipse, spread 60": (light("AREA", rotation([1, 0.3, 0], 0.4), (1.5, 0.3, 2), shape="ELLIPSE",
                                      size=2, size_y=1.3, spread=math.radians(60)), "area"),
    "area square near, spread 30": (light("AREA", position=(0.3, 0.1, 1.0), size=3,
                                          spread=math.radians(30)), "area"),
    "area disk scaled": (light("AREA", rotation([0, 1, 0], 2.5) @ np.diag([2.0, 0.5, 1.0]), (0.1, 0, -1),
                               shape="DISK", size=1.5), "area"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_each_type_matches_the_midpoint_reference(name):
    """Fast projection (caps, zonal rotation, area quadrature) against the ray-by-ray midpoint rule."""
    source, where = CASES[name]
    fast = project_light_source(source, CENTRE, 3)[:, 0]
    if where == "sun":
        axis, theta = source.matrix[:3, 2], 0.6 * source.angle
    elif where == "area":
        axis, theta = source.matrix[:3, 2], math.pi / 2 + 0.01
    else:
        axis = source.position - CENTRE
        theta = math.asin(source.radius / np.linalg.norm(axis)) + 0.01
    slow = light_projection_by_midpoints(source, CENTRE, 3, axis, theta, MIDPOINT_N, MIDPOINT_N)
    assert abs(fast[0]) > 0
    np.testing.assert_allclose(fast, slow, rtol=0, atol=MIDPOINT_TOLERANCE * abs(fast[0]))


#: How far from converged the fast quadratures may be, as a fraction of the DC: the spots' panels
#: (split where the edge meets the light's rim or touches a meridian, graded there) measured at
#: most 2.4e-11 against 8 times the panels and twice the nodes (a uniform azimuth rule left
#: 1.4e-3 on the scaled hard edge); the area quadrature 5e-11 against four times its nodes.
CONVERGED = 1e-9


@pytest.mark.parametrize("name", [n for n in CASES if n.startswith(("spot", "area"))])
def test_fast_quadratures_have_converged(name, monkeypatch):
    from shprt_addon.core.lights import area_quadrature, caps
    source = CASES[name][0]
    fast = project_light_source(source, CENTRE, 5)[:, 0]
    monkeypatch.setattr(caps, "PHI_PANELS", 256)
    monkeypatch.setattr(caps, "PHI_GAUSS", 16)
    monkeypatch.setattr(caps, "THETA_NODES", 48)
    monkeypatch.setattr(area_quadrature, "PSI_NODES", 64)
    monkeypatch.setattr(area_quadrature, "PHI_NODES_PER_PANEL", 16)
    monkeypatch.setattr(area_quadrature, "MAX_PANEL", area_quadrature.MAX_PANEL / 4)
    fine = project_light_source(source, CENTRE, 5)[:, 0]
    np.testing.assert_allclose(fast, fine, rtol=0, atol=CONVERGED * abs(fine[0]))


def test_azimuth_panels_integrate_a_square_root_kink_exactly():
    """The integral of sqrt(max(0, cos phi)) over the circle, with square-root kinks at +-pi/2, is
    B(1/2, 3/4) = Gamma(1/2) Gamma(3/4) / Gamma(5/4): with breaks there the graded panels meet it to
    rounding; with none the same nodes miss it by far more. The weights sum to 2 pi either way."""
    from shprt_addon.core.lights.caps import azimuth_nodes
    exact = math.gamma(0.5) * math.gamma(0.75) / math.gamma(1.25)
    for breaks, tolerance in (([math.pi / 2, 3 * math.pi / 2], 1e-12), ([], None)):
        phi, w = azimuth_nodes(breaks)
        assert w.sum() == pytest.approx(2 * math.pi, rel=1e-14)
        assert ((phi >= 0) & (phi < 2 * math.pi)).all()
        error = abs(float(np.sqrt(np.maximum(0.0, np.cos(phi))) @ w) - exact)
        if tolerance is None:
            assert error > 1e-6
        else:
            assert error < tolerance


def test_cap_zonal_matches_its_closed_form_and_the_rotation_module():
    for half in (0.05, 0.4, 1.0, math.pi / 2, 2.5, math.pi):
        np.testing.assert_allclose(cap_zonal(half, 5), cap_zonal_closed_form(half, 5), atol=ROUNDING)
    zonal = cap_zonal(0.6, 4)
    up = zonal_towards(zonal, [0, 0, 1])
    d = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    axis = np.cross([0, 0, 1], d)
    turn = rotation(axis, math.acos(d[2]))
    np.testing.assert_allclose(zonal_towards(zonal, d), rotate_sh(up, turn), atol=1e-9)


def test_whole_sphere_cap_is_only_dc():
    np.testing.assert_allclose(cap_zonal(math.pi, 5), [math.sqrt(4 * math.pi), 0, 0, 0, 0], atol=ROUNDING)


def test_sun_units_give_its_strength_on_a_face_on_plane():
    """E = S on a plane facing the sun, for every disc up to a hemisphere (Cycles normalises
    the disc to its strength). A cap within the hemisphere about the normal n sees
    max(0, cos) = cos = (4 pi / 3) sum_m Y_1m(n) Y_1m(w), a band-1 function, so the exact
    irradiance is (4 pi / 3) Y_1(n) . L_1: no truncation."""
    for degrees in (0.0, 0.5, 10.0, 90.0, 180.0):
        sun = light("SUN", rotation([0.3, 1, 0], 1.1), angle=math.radians(degrees), strength=(3.0, 2.0, 1.0))
        c = project_light_source(sun, CENTRE, 3)
        towards = sun.matrix[:3, 2][None, :]
        face_on = 4.0 * math.pi / 3.0 * sh_basis(towards, 2)[0, 1:4] @ c[1:4]
        np.testing.assert_allclose(face_on, [3.0, 2.0, 1.0], rtol=1e-12)


def test_sun_of_angle_zero_is_the_delta_exactly():
    for direction in ([0, 0, 1], [0, 0, -1], [1, 2, -3]):
        d = np.asarray(direction, float) / np.linalg.norm(direction)
        turn = rotation(np.cross([0, 0, 1], d) if abs(d[2]) < 1 else [1, 0, 0],
                        math.acos(np.clip(d[2], -1, 1)))
        sun = light("SUN", turn, strength=(2.0, 1.0, 0.5))
        expected = np.outer(sh_basis(d[None, :], 5)[0], [2.0, 1.0, 0.5])
        np.testing.assert_allclose(project_light_source(sun, CENTRE, 5), expected, atol=ROUNDING)


def test_small_sun_tends_to_the_delta():
    delta = project_light_source(light("SUN", rotation([1, 0, 0], 0.3)), CENTRE, 5)
    tiny = project_light_source(light("SUN", rotation([1, 0, 0], 0.3), angle=1e-9), CENTRE, 5)
    np.testing.assert_allclose(tiny, delta, atol=1e-12)


def test_sun_of_180_degrees_is_a_uniform_hemisphere():
    """Radiance S / pi over the upper hemisphere: DC = S/pi * 2 pi Y00, band 1 z = S/pi * pi Y1."""
    c = project_light_source(light("SUN", angle=math.pi), CENTRE, 3)[:, 0]
    assert c[0] == pytest.approx(2.0 * 0.5 / math.sqrt(math.pi), rel=1e-12)
    assert c[2] == pytest.approx(math.sqrt(3 / (4 * math.pi)), rel=1e-12)
    np.testing.assert_allclose(c[[1, 3, 4, 5, 7, 8]], 0, atol=ROUNDING)
    assert c[6] == pytest.approx(0.0, abs=ROUNDING)          # integral of P_2 over a hemisphere is 0


def test_point_of_radius_zero_is_a_delta_of_intensity_p_over_4pi():
    p = light("POINT", position=(0.2, -0.1, 2.3), strength=(4 * math.pi, 0, 1))
    c = project_light_source(p, CENTRE, 3)
    expected = sh_basis(np.array([[0, 0, 1.0]]), 3)[0] / 4.0          # I / d^2, I = P/(4 pi), d = 2
    np.testing.assert_allclose(c[:, 0], expected, atol=ROUNDING)
    np.testing.assert_allclose(c[:, 1], 0, atol=ROUNDING)
    small = project_light_source(light("POINT", position=(0.2, -0.1, 2.3), radius=1e-5,
                                       soft_falloff=False, strength=(4 * math.pi, 0, 1)), CENTRE, 3)
    np.testing.assert_allclose(small, c, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind, settings", [("POINT", dict(radius=1e-200)),
                                            ("POINT", dict(radius=1e-200, soft_falloff=False)),
                                            ("SPOT", dict(radius=1e-200, spot_size=1.0)),
                                            ("AREA", dict(size=1e-160)), ("AREA", dict(size=1e-300)),
                                            ("SUN", dict(angle=1e-300))])
def test_the_tiniest_lights_are_their_delta_not_an_overflow(kind, settings):
    """Radius 1e-200 (r^2 underflows), an area of 1e-320 (1 / A overflows), a sun of 1e-300 rad:
    finite, and the same as the light of no size."""
    place = dict(position=CENTRE + [0.0, 0.0, 2.0])
    tiny = project_light_source(light(kind, **place, **settings), CENTRE, 3)
    zero = project_light_source(light(kind, **place, **{k: (0.0 if k in ("radius", "size", "angle") else v)
                                                        for k, v in settings.items()}), CENTRE, 3)
    assert np.all(np.isfinite(tiny)) and abs(tiny[0, 0]) > 0
    np.testing.assert_allclose(tiny, zero, rtol=1e-12, atol=0)


def test_point_of_radius_zero_at_the_centre_is_refused():
    with pytest.raises(ValueError, match="radius 0 at the centre"):
        project_light_source(light("POINT", position=CENTRE), CENTRE, 3)
    # within rounding of the centre of a 2 m group: refused too, not a 1e18 delta
    with pytest.raises(ValueError, match="radius 0 at the centre"):
        project_light_source(light("POINT", position=CENTRE + [1e-9, 0, 0]), CENTRE, 3, group_size=2.0)
    with pytest.raises(ValueError, match="size 0 at the centre"):
        project_light_source(light("AREA", position=CENTRE + [0, 0, 1e-9], size=0.0), CENTRE, 3, group_size=2.0)
    assert np.all(np.isfinite(project_light_source(light("POINT", position=CENTRE + [1e-3, 0, 0]), CENTRE, 3,
                                                   group_size=2.0)))


def test_centre_inside_a_sphere_light_is_uniform():
    c = project_light_source(light("POINT", position=CENTRE + [0.1, 0, 0], radius=0.5, soft_falloff=False),
                             CENTRE, 3)[:, 0]
    assert c[0] == pytest.approx(math.sqrt(4 * math.pi) / (4 * math.pi ** 2 * 0.25), rel=1e-12)
    np.testing.assert_allclose(c[1:], 0, atol=ROUNDING)


def test_spot_of_size_zero_lights_nothing_and_the_centre_outside_its_cone_gets_nothing():
    beneath = dict(position=CENTRE + [0, 0, 2], radius=0.1)
    assert not np.any(project_light_source(light("SPOT", spot_size=0.0, **beneath), CENTRE, 3))
    assert not np.any(project_light_source(light("SPOT", spot_size=0.0, radius=0.0,
                                                 position=CENTRE + [0, 0, 2]), CENTRE, 3))
    # pointing up (its -Z turned to +Z), away from the centre below it
    assert not np.any(project_light_source(light("SPOT", rotation([1, 0, 0], math.pi), **beneath), CENTRE, 3))
    # a wide spot pointing down at the centre is the point light
    spot = project_light_source(light("SPOT", spot_size=math.radians(120), **beneath), CENTRE, 3)
    point = project_light_source(light("POINT", **beneath), CENTRE, 3)
    np.testing.assert_allclose(spot, point, rtol=1e-9, atol=1e-15)


def test_spot_cosines_take_the_direction_into_the_spots_own_frame():
    """Turned and uniformly scaled, the cosine is the one to the axis; scaled by 2 along x, a
    direction at angle t from the axis in the x-z plane is at atan(tan(t) / 2) in the spot's frame."""
    dirs = np.random.default_rng(3).normal(size=(500, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    turned = light("SPOT", rotation([1, 2, 0.5], 1.1) * 3.0)
    np.testing.assert_allclose(turned.spot_cosines(dirs), dirs @ turned.axis(2), rtol=0, atol=ROUNDING)
    stretched = light("SPOT", np.diag([2.0, 1.0, 1.0]))
    t = np.linspace(0.0, 1.5, 16)
    along_x = np.stack([np.sin(t), np.zeros_like(t), np.cos(t)], axis=1)
    np.testing.assert_allclose(stretched.spot_cosines(along_x), np.cos(np.arctan(np.tan(t) / 2.0)), atol=ROUNDING)
    along_y = np.stack([np.zeros_like(t), np.sin(t), np.cos(t)], axis=1)
    np.testing.assert_allclose(stretched.spot_cosines(along_y), np.cos(t), atol=ROUNDING)


@pytest.mark.parametrize("name", [n for n in CASES if n.startswith("spot scaled")])
def test_scaled_spot_cases_have_their_edge_across_the_light(name):
    """The scaled cases test the splits only if the cone's edge crosses the light's disk: over
    the directions that meet it, the spot factor must run from (nearly) 0 to 1."""
    from shprt_addon.core.lights.cycles_units import spot_attenuation
    source = CASES[name][0]
    towards = source.position - CENTRE
    d = np.linalg.norm(towards)
    rng = np.random.default_rng(5)
    dirs = towards / d + rng.uniform(-1, 1, size=(20000, 3)) * source.radius / d
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    on_light = dirs[dirs @ (towards / d) >= math.cos(math.asin(source.radius / d))]
    factor = spot_attenuation(source.spot_cosines(on_light), source.spot_size, source.spot_blend)
    assert factor.min() < 0.01 and factor.max() > 0.99
    # and the scale matters here: the round cone of the same rotation gives another projection
    round_cone = LightSource(source.name, "SPOT", source.strength, source.matrix.copy(), radius=source.radius,
                             soft_falloff=source.soft_falloff, spot_size=source.spot_size,
                             spot_blend=source.spot_blend)
    round_cone.matrix[:3, :3] = source.matrix[:3, :3] @ np.linalg.inv(SCALED_SPOT)
    scaled, unscaled = project_light_source(source, CENTRE, 3), project_light_source(round_cone, CENTRE, 3)
    assert np.max(np.abs(scaled - unscaled)) > 0.05 * abs(scaled[0, 0])


def test_a_spot_that_cannot_be_taken_into_its_frame_is_refused_by_name():
    flat = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 0.0]])    # its axes in one plane
    spot = light("SPOT", flat, (0, 0, 3), radius=0.2)
    with pytest.raises(ValueError, match="light 'test SPOT': its transform has a zero scale"):
        project_light_source(spot, CENTRE, 3)


def test_area_of_size_zero_is_a_lambertian_point_and_small_areas_tend_to_it():
    tilt = rotation([1, 0, 0], 0.5)
    zero = project_light_source(light("AREA", tilt, CENTRE + [0, 0, 3], size=0.0), CENTRE, 3)
    cos_a = math.cos(0.5)
    expected = cos_a / (math.pi * 9.0) * sh_basis(np.array([[0, 0, 1.0]]), 3)[0]
    np.testing.assert_allclose(zero[:, 0], expected, atol=ROUNDING)
    small = project_light_source(light("AREA", tilt, CENTRE + [0, 0, 3], size=1e-4), CENTRE, 3)
    np.testing.assert_allclose(small, zero, rtol=1e-6, atol=1e-9 * zero[0, 0])


def test_area_of_size_1e6_is_the_uniform_hemisphere_below_it():
    """A 1e6 m square 1 m above: radiance P / (pi A) over (nearly) the whole upper hemisphere."""
    area = light("AREA", position=CENTRE + [0, 0, 1], size=1e6, strength=(1e12, 1e12, 1e12))
    c = project_light_source(area, CENTRE, 3)[:, 0]
    hemisphere = project_light_source(light("SUN", angle=math.pi), CENTRE, 3)[:, 0]   # S / pi over it
    np.testing.assert_allclose(c, hemisphere, rtol=0, atol=2e-6)


def test_area_behind_the_centre_gives_nothing_and_spread_zero_is_the_beam():
    above_facing_up = light("AREA", rotation([1, 0, 0], math.pi), CENTRE + [0, 0, 1], size=2.0)
    assert not np.any(project_light_source(above_facing_up, CENTRE, 3))
    beam = project_light_source(light("AREA", position=CENTRE + [0.5, 0, 1], size=2.0, spread=0.0,
                                      strength=(4.0, 4.0, 4.0)), CENTRE, 3)[:, 0]
    np.testing.assert_allclose(beam, 1.0 * sh_basis(np.array([[0, 0, 1.0]]), 3)[0], atol=ROUNDING)  # P/A = 1
    missed = project_light_source(light("AREA", position=CENTRE + [1.5, 0, 1], size=2.0, spread=0.0), CENTRE, 3)
    assert not np.any(missed)


@pytest.mark.parametrize("kind", ["SUN", "POINT", "SPOT", "AREA"])
@pytest.mark.parametrize("up", [True, False])
def test_every_type_at_the_poles_and_at_strength_0_and_1e9(kind, up):
    """Straight up and straight down: finite, only zonal coefficients, linear in the strength."""
    flip = np.eye(3) if up else rotation([1, 0, 0], math.pi)
    position = CENTRE + ([0, 0, 3] if up else [0, 0, -3])
    # suns, spots and area lights shine along -Z: up there, facing the centre is the unturned light
    turn = flip if kind != "SUN" else (np.eye(3) if up else rotation([1, 0, 0], math.pi))
    settings = {"SUN": dict(angle=0.1), "POINT": dict(radius=0.3), "SPOT": dict(radius=0.3),
                "AREA": dict(shape="DISK", size=1.0, spread=math.radians(90))}[kind]   # round: zonal
    base = project_light_source(light(kind, turn, position, **settings), CENTRE, 5)
    big = project_light_source(light(kind, turn, position, strength=(1e9, 1e9, 1e9), **settings), CENTRE, 5)
    none = project_light_source(light(kind, turn, position, strength=(0, 0, 0), **settings), CENTRE, 5)
    assert np.all(np.isfinite(big)) and not np.any(none)
    np.testing.assert_allclose(big, 1e9 * base, rtol=1e-12)
    zonal = [0, 2, 6, 12, 20]
    others = np.delete(base[:, 0], zonal)
    assert np.max(np.abs(others)) < 1e-9 * abs(base[0, 0])
    assert base[2, 0] * (1 if up else -1) > 0


def test_angle_from_distant():
    p = light("POINT", position=(0, 0, 10))
    points = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0]])
    assert angle_from_distant(p, [0, 0, 0], points) == pytest.approx(math.degrees(math.atan(0.1)))
    assert angle_from_distant(light("SUN"), [0, 0, 0], points) == 0.0


def test_bad_light_settings_name_the_light():
    with pytest.raises(ValueError, match="light 'test POINT': radius"):
        light("POINT", radius=-1.0)
    with pytest.raises(ValueError, match="not finite"):
        light("SUN", strength=(math.nan, 0, 0))


#: Random rays that land within float rounding of a light's outline may be counted in by one
#: side and out by the other (their measure is zero; at 20000 rays a couple at most).
OUTLINE_RAYS = 2


@pytest.mark.parametrize("name", list(CASES))
def test_picture_radiance_matches_the_ray_by_ray_reference(name):
    """core/lights/radiance.py (project-env's --preview) against the reference's radiance_seen, ray
    by ray over the whole sphere: the same value on every ray but those on the outline."""
    from shprt_addon.core.lights.radiance import drawable_size, light_radiance
    from shprt_addon.reference.light_projection_reference import radiance_seen
    source, _ = CASES[name]
    rng = np.random.default_rng(7)
    dirs = rng.normal(size=(20000, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    ours = light_radiance(source, CENTRE, dirs)[:, 0]
    reference = radiance_seen(source, CENTRE, dirs)
    assert np.count_nonzero(reference) > 20                     # the rays do meet the light
    differ = ~np.isclose(ours, reference, rtol=ROUNDING, atol=0.0)
    assert np.count_nonzero(differ) <= OUTLINE_RAYS, (name, np.count_nonzero(differ))
    assert drawable_size(source, CENTRE) > 0.0


def test_deltas_have_no_picture():
    from shprt_addon.core.lights.radiance import drawable_size, light_radiance
    deltas = [light("SUN", angle=0.0), light("POINT", position=(0, 0, 2), radius=0.0),
              light("AREA", position=(0, 0, 2), size=0.0), light("POINT", position=CENTRE, radius=0.5)]
    for source in deltas:
        assert drawable_size(source, CENTRE) == 0.0
        assert not np.any(light_radiance(source, CENTRE, np.eye(3)))

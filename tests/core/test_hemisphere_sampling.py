"""The hemisphere samplers: exact identities, inversion round trips and stratification.

In the manner of pbrt-v4's sampling tests: each sampler is mapped back to the unit
square it came from (the concentric map's inverse is written here, after pbrt-v4's
``InvertUniformDiskConcentricSample``, as the module has none) so the structure a
sampler promises - one point per stratum, one Sobol point per elementary interval -
is checked on the numbers the bake uses, not on a copy of its formulas.
"""

import math

import numpy as np
import pytest

from shprt_addon.core.sampling.hemisphere import (SAMPLERS, _nested_uniform_scramble, _reverse_bits32,
                                                 _sobol_dimension_1, check_sampler, disk_to_cosine_hemisphere,
                                                 fibonacci_hemisphere, sobol_owen_hemisphere,
                                                 square_to_disk_concentric, stratified_grid_shape,
                                                 stratified_hemisphere)

#: float64 rounding through sqrt, sin/cos and atan of values of order 1 (a few ulps each).
ROUNDING = 1e-12
#: The first moments of the density cos(theta) / pi on the hemisphere: E[z] = 2/3, E[z^2] = 1/2,
#: E[x] = E[y] = 0, Var z = 1/2 - 4/9 = 1/18 and Var x = Var y = E[r^2 cos^2 phi] = 1/4.
MEAN_Z, MEAN_Z2, VAR_Z, VAR_XY = 2.0 / 3.0, 0.5, 1.0 / 18.0, 0.25
#: Owen (1997), "Monte Carlo variance of scrambled net quadrature": a scrambled (0, m, 2)-net
#: in base 2 has at most 3 times the variance of as many independent points (b^t ((b+1)/(b-1))^(s-1));
#: a jittered grid has at most the independent variance. So 3 bounds both random samplers.
NET_VARIANCE_FACTOR = 3.0
#: Standard deviations allowed for a random sampler's mean: a fixed seed, so the outcome is
#: fixed; 5 sigma means a correct sampler fails with probability below 1e-6 for a new seed.
SIGMAS = 5.0
#: The midpoint rule's error for the Fibonacci set's mean z, (1/N) sum sqrt((j + 1/2)/N) - 2/3,
#: tends to -zeta(-1/2, 1/2) N^(-3/2) = (1 - 2^(-1/2)) * -zeta(-1/2) N^(-3/2) from below
#: (Euler-Maclaurin for a power with a singular derivative; zeta(-1/2) = -0.2078862250...).
FIBONACCI_Z_CONSTANT = (1.0 - 2.0 ** -0.5) * 0.2078862250
GOLDEN_FRACTION = 0.6180339887498949     # 1 / golden ratio, (sqrt 5 - 1) / 2


def invert_disk_concentric(xs, ys):
    """(u1, u2) in [0, 1]^2 that :func:`square_to_disk_concentric` maps to the disk points (xs, ys).

    Where |x| >= |y| the forward map took the first branch (r = a, phi = pi/4 b/a, |phi| <= pi/4),
    so a = sign(x) rho and b = a (4/pi) atan(y/x); elsewhere r = b, pi/2 - phi = pi/4 a/b,
    so b = sign(y) rho and a = b (4/pi) atan(x/y). On the diagonals both branches agree.
    """
    xs, ys = np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64)
    rho = np.hypot(xs, ys)
    first = np.abs(xs) >= np.abs(ys)
    with np.errstate(divide="ignore", invalid="ignore"):
        a_first = np.copysign(rho, xs)
        b_first = a_first * (4.0 / math.pi) * np.arctan(ys / xs)
        b_second = np.copysign(rho, ys)
        a_second = b_second * (4.0 / math.pi) * np.arctan(xs / ys)
    a = np.where(first, a_first, a_second)
    b = np.where(first, b_first, b_second)
    a = np.where(rho == 0.0, 0.0, a)
    b = np.where(rho == 0.0, 0.0, b)
    return (a + 1.0) / 2.0, (b + 1.0) / 2.0


def invert_cosine_hemisphere(directions):
    """(u1, u2) of directions (..., 3) made by the concentric map and Malley's lift (x, y kept)."""
    return invert_disk_concentric(directions[..., 0], directions[..., 1])


def assert_unit_upper_hemisphere(directions):
    np.testing.assert_allclose(np.linalg.norm(directions, axis=-1), 1.0, atol=ROUNDING)
    assert np.all(directions[..., 2] >= 0.0)
    assert np.all(np.isfinite(directions))


def random_sampler(sampler):
    return {"stratified": stratified_hemisphere, "sobol": sobol_owen_hemisphere}[sampler]


# --- the square-to-disk map and its inverse ------------------------------------------------------------

def test_concentric_map_known_points():
    """Centre to centre, edge midpoints to the axes, the corner (1, 1) to the diagonal at radius 1."""
    u1 = np.array([0.5, 1.0, 0.5, 0.0, 0.5, 1.0, 0.0])
    u2 = np.array([0.5, 0.5, 1.0, 0.5, 0.0, 1.0, 0.0])
    x, y = square_to_disk_concentric(u1, u2)
    h = math.sqrt(0.5)
    np.testing.assert_allclose(x, [0, 1, 0, -1, 0, h, -h], atol=ROUNDING)
    np.testing.assert_allclose(y, [0, 0, 1, 0, -1, h, -h], atol=ROUNDING)


def test_concentric_map_sends_squares_to_circles():
    """Shirley-Chiu's map takes the square of half-size s about the centre onto the circle of radius s:
    |disk point| = max(|2 u1 - 1|, |2 u2 - 1|), which is what keeps it area-preserving and strata compact."""
    u1, u2 = np.random.default_rng(0).random((2, 10000))
    x, y = square_to_disk_concentric(u1, u2)
    np.testing.assert_allclose(np.hypot(x, y), np.maximum(np.abs(2 * u1 - 1), np.abs(2 * u2 - 1)),
                               atol=ROUNDING)


def test_concentric_map_round_trip():
    """Square -> disk -> square gives the inputs back, on random points and on the diagonals and axes."""
    rng = np.random.default_rng(1)
    t = rng.random(500)
    u1 = np.concatenate([rng.random(5000), t, t, np.full(500, 0.5), t])
    u2 = np.concatenate([rng.random(5000), t, 1 - t, t, np.full(500, 0.5)])
    back1, back2 = invert_disk_concentric(*square_to_disk_concentric(u1, u2))
    np.testing.assert_allclose(back1, u1, atol=ROUNDING)
    np.testing.assert_allclose(back2, u2, atol=ROUNDING)


def test_disk_lift_is_unit_and_keeps_x_y():
    """Malley's method: (x, y) stays, z = sqrt(1 - x^2 - y^2); the rim lands on the horizon."""
    rng = np.random.default_rng(2)
    x, y = square_to_disk_concentric(*rng.random((2, 1000)))
    d = disk_to_cosine_hemisphere(x, y)
    assert_unit_upper_hemisphere(d)
    np.testing.assert_array_equal(d[:, 0], x)
    np.testing.assert_array_equal(d[:, 1], y)
    np.testing.assert_allclose(disk_to_cosine_hemisphere(np.array([1.0, 0.0]), np.array([0.0, 0.0])),
                               [[1, 0, 0], [0, 0, 1]], atol=0)


# --- the Fibonacci set -------------------------------------------------------------------------------------

@pytest.mark.parametrize("rays", [1, 2, 7, 64, 257, 1024])
def test_fibonacci_is_unit_upper_and_fixed(rays):
    d = fibonacci_hemisphere(rays)
    assert d.shape == (rays, 3) and d.dtype == np.float64
    assert_unit_upper_hemisphere(d)
    assert np.all(d[:, 2] > 0.0)                       # r^2 <= 1 - 1/(2N): never on the horizon
    np.testing.assert_array_equal(fibonacci_hemisphere(rays), d)


@pytest.mark.parametrize("rays", [1, 16, 100, 1024])
def test_fibonacci_structure_equal_areas_and_golden_angle(rays):
    """Point i sits on the circle that halves the disk area of ring i, 1 - z_i^2 = (i + 1/2) / N
    (equal areas on the disk, so equal cosine-weighted measure), at azimuth 2 pi i / golden ratio."""
    d = fibonacci_hemisphere(rays)
    i = np.arange(rays)
    np.testing.assert_allclose(1.0 - d[:, 2] ** 2, (i + 0.5) / rays, atol=ROUNDING)
    azimuth_turns = np.arctan2(d[:, 1], d[:, 0]) / (2 * math.pi)
    offset = (azimuth_turns - i * GOLDEN_FRACTION) % 1.0           # 0 (or 1 by rounding) modulo a turn
    np.testing.assert_allclose(np.minimum(offset, 1.0 - offset), 0.0, atol=1e-9)


@pytest.mark.parametrize("rays", [1, 2, 3, 16, 64, 256, 1000, 4096])
def test_fibonacci_mean_z_is_two_thirds_within_the_midpoint_error(rays):
    """Mean z is the midpoint rule for the integral of sqrt(t) over [0, 1], = 2/3: the error is positive
    (sqrt is concave) and below its Euler-Maclaurin limit FIBONACCI_Z_CONSTANT N^(-3/2)."""
    error = fibonacci_hemisphere(rays)[:, 2].mean() - MEAN_Z
    assert 0.0 < error <= FIBONACCI_Z_CONSTANT * rays ** -1.5


@pytest.mark.parametrize("rays", list(range(1, 40)) + [64, 100, 256, 1000, 1024, 4096])
def test_fibonacci_mean_x_y_vanish_within_the_weyl_bound(rays):
    """|mean (x + i y)| <= 2 / (N sin(pi g)) for the golden fraction g: the partial sums of
    exp(2 pi i j g) are bounded by 1 / sin(pi g) (a geometric series), and Abel summation with the
    increasing radii r_j <= 1 at most doubles that."""
    d = fibonacci_hemisphere(rays)
    assert abs(complex(d[:, 0].mean(), d[:, 1].mean())) <= 2.0 / (rays * math.sin(math.pi * GOLDEN_FRACTION))


# --- the jittered grid -------------------------------------------------------------------------------------

@pytest.mark.parametrize("rays, shape", [(1, (1, 1)), (12, (3, 4)), (37, (1, 37)), (50, (5, 10)),
                                         (64, (8, 8)), (256, (16, 16)), (1000, (25, 40))])
def test_stratified_grid_shape_is_the_most_square_factorisation(rays, shape):
    assert stratified_grid_shape(rays) == shape


@pytest.mark.parametrize("rays", [1, 12, 37, 64])
def test_stratified_puts_one_point_in_each_stratum(rays):
    """Mapped back to the square, ray k of every point lies in cell (k mod columns, k div columns)."""
    columns, rows = stratified_grid_shape(rays)
    d = stratified_hemisphere(rays, seed=5, point_indices=np.arange(30))
    assert d.shape == (30, rays, 3)
    assert_unit_upper_hemisphere(d)
    u1, u2 = invert_cosine_hemisphere(d)
    k = np.arange(rays)
    jitter_x = u1 * columns - (k % columns)
    jitter_y = u2 * rows - (k // columns)
    for jitter in (jitter_x, jitter_y):
        assert np.all(jitter >= -ROUNDING * columns * rows) and np.all(jitter <= 1.0 + ROUNDING * columns * rows)


def test_stratified_jitters_are_uncorrelated():
    """The two jitters of a ray come from different streams: their correlation over n rays is within
    SIGMAS / sqrt(n) of zero (the standard error of a correlation of independent variables)."""
    columns, rows = stratified_grid_shape(64)
    u1, u2 = invert_cosine_hemisphere(stratified_hemisphere(64, seed=5, point_indices=np.arange(200)))
    k = np.arange(64)
    jitter_x, jitter_y = (u1 * columns - k % columns).ravel(), (u2 * rows - k // columns).ravel()
    assert abs(np.corrcoef(jitter_x, jitter_y)[0, 1]) < SIGMAS / math.sqrt(jitter_x.size)


# --- the Owen-scrambled Sobol set ------------------------------------------------------------------------

def test_reverse_bits_is_the_van_der_corput_sequence():
    """Sobol's first dimension is the radical inverse in base 2: 0, 1/2, 1/4, 3/4, 1/8, 5/8, 3/8, 7/8."""
    got = _reverse_bits32(np.arange(8, dtype=np.uint32)).astype(np.float64) * 2.0 ** -32
    np.testing.assert_array_equal(got, [0, 0.5, 0.25, 0.75, 0.125, 0.625, 0.375, 0.875])
    values = np.random.default_rng(3).integers(0, 2 ** 32, 1000, dtype=np.uint64)
    reference = [int(f"{int(v):032b}"[::-1], 2) for v in values]
    np.testing.assert_array_equal(_reverse_bits32(values), np.array(reference, dtype=np.uint32))


def test_sobol_second_dimension_generator_is_pascals_triangle():
    """The generator matrix of x + 1 is Pascal's triangle mod 2 (pbrt-v4's SobolMatrices32 row 1:
    0x80000000, 0xc0000000, 0xa0000000, 0xf0000000, ...): column j has bit (31 - k) set iff
    C(j, k) is odd, i.e. k & j == k (Lucas' theorem); other indices XOR the columns of their bits."""
    columns = _sobol_dimension_1(np.uint32(1) << np.arange(32, dtype=np.uint32))
    pascal = [sum(1 << (31 - k) for k in range(j + 1) if k & j == k) for j in range(32)]
    np.testing.assert_array_equal(columns, np.array(pascal, dtype=np.uint32))
    assert list(columns[:4]) == [0x80000000, 0xC0000000, 0xA0000000, 0xF0000000]
    got = _sobol_dimension_1(np.arange(8, dtype=np.uint32)).astype(np.float64) * 2.0 ** -32
    np.testing.assert_array_equal(got, [0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875])


def elementary_interval_counts(u1, u2, m):
    """For each split k + (m - k) = m, how many points lie in each 2^-k by 2^-(m-k) box: (m + 1, 2^m)."""
    counts = []
    for k in range(m + 1):
        cell = np.floor(u1 * 2 ** k).astype(np.int64) * 2 ** (m - k) + np.floor(u2 * 2 ** (m - k)).astype(np.int64)
        counts.append(np.bincount(cell, minlength=2 ** m))
    return np.array(counts)


@pytest.mark.parametrize("m", [0, 1, 3, 6, 8])
def test_unscrambled_sobol_pairs_are_a_0_m_2_net(m):
    """The first 2^m pairs (van der Corput, x + 1) hold one point in every elementary interval of area 2^-m."""
    i = np.arange(2 ** m, dtype=np.uint32)
    u1 = _reverse_bits32(i).astype(np.float64) * 2.0 ** -32
    u2 = _sobol_dimension_1(i).astype(np.float64) * 2.0 ** -32
    assert np.all(elementary_interval_counts(u1, u2, m) == 1)


@pytest.mark.parametrize("m", [0, 1, 2, 5, 8])
def test_owen_scrambled_sobol_keeps_stratification(m):
    """Each point's 2^m directions, mapped back to the square, hold exactly one point in every
    elementary interval (Owen scrambling and the hashed index shuffle keep the (0, m, 2)-net).
    The samples sit at the centres of 2^-24 cells, far from every box edge tested, so floor is exact."""
    rays = 2 ** m
    d = sobol_owen_hemisphere(rays, seed=11, point_indices=np.arange(20))
    assert d.shape == (20, rays, 3)
    assert_unit_upper_hemisphere(d)
    u1, u2 = invert_cosine_hemisphere(d)
    for p in range(20):
        assert np.all(elementary_interval_counts(u1[p], u2[p], m) == 1), f"point {p}"


def test_owen_scramble_is_a_bijection_on_aligned_blocks():
    """Nested uniform scrambling permutes the 2^m values of each aligned block among themselves
    (bit k of the result depends only on bits >= k of the input), so it shuffles whole nets."""
    x = np.arange(256, dtype=np.uint32)
    for seed in (0, 1, 0xDEADBEEF):
        out = _nested_uniform_scramble(x, np.full(256, seed, dtype=np.uint32))
        assert len(np.unique(out)) == 256
        assert len(np.unique(out >> np.uint32(8))) == 1


def test_owen_scramble_changes_with_the_seed():
    x = np.arange(256, dtype=np.uint32)
    a = _nested_uniform_scramble(x, np.full(256, 1, dtype=np.uint32))
    b = _nested_uniform_scramble(x, np.full(256, 2, dtype=np.uint32))
    assert np.mean(a == b) < 0.1


# --- what both random samplers promise ------------------------------------------------------------------

@pytest.mark.parametrize("sampler", ["stratified", "sobol"])
def test_random_sampler_moments_are_cosine_weighted(sampler):
    """Over P points of N rays, mean z = 2/3, mean z^2 = 1/2, mean x = mean y = 0 within SIGMAS standard
    errors sqrt(NET_VARIANCE_FACTOR Var / (P N)). A uniform hemisphere (mean z = 1/2) fails by 50 sigma."""
    points, rays = 64, 256
    d = random_sampler(sampler)(rays, 7, np.arange(points)).reshape(-1, 3)
    n = points * rays
    sigma_z = math.sqrt(NET_VARIANCE_FACTOR * VAR_Z / n)
    sigma_xy = math.sqrt(NET_VARIANCE_FACTOR * VAR_XY / n)
    assert abs(d[:, 2].mean() - MEAN_Z) < SIGMAS * sigma_z
    # Var z^2 = E[z^4] - 1/4 = 1/3 - 1/4 = 1/12 under cos/pi (z^2 is uniform on [0, 1]).
    assert abs((d[:, 2] ** 2).mean() - MEAN_Z2) < SIGMAS * math.sqrt(NET_VARIANCE_FACTOR / 12 / n)
    assert abs(d[:, 0].mean()) < SIGMAS * sigma_xy
    assert abs(d[:, 1].mean()) < SIGMAS * sigma_xy


@pytest.mark.parametrize("sampler", ["stratified", "sobol"])
def test_random_sampler_is_deterministic_and_chunk_independent(sampler):
    """Point i's rays depend on (seed, i) only: one call over 0..9 equals the calls over 0..3 and 4..9,
    and the same call twice is bit-identical (a bake split into chunks gives the same result)."""
    draw = random_sampler(sampler)
    whole = draw(32, 3, np.arange(10))
    np.testing.assert_array_equal(whole, draw(32, 3, np.arange(10)))
    np.testing.assert_array_equal(whole, np.concatenate([draw(32, 3, np.arange(4)), draw(32, 3, np.arange(4, 10))]))
    np.testing.assert_array_equal(whole[7], draw(32, 3, [7])[0])


@pytest.mark.parametrize("sampler", ["stratified", "sobol"])
def test_random_sampler_differs_between_points_and_seeds(sampler):
    draw = random_sampler(sampler)
    d = draw(16, 3, np.arange(2))
    assert not np.any(np.all(d[0] == d[1], axis=-1))
    assert not np.any(np.all(d == draw(16, 4, np.arange(2)), axis=-1))


def test_check_sampler_names_the_choices():
    for sampler in SAMPLERS:
        assert check_sampler(sampler) == sampler
    with pytest.raises(ValueError, match="sampler must be one of .*got 'halton'") as caught:
        check_sampler("halton")
    assert all(sampler in str(caught.value) for sampler in SAMPLERS)

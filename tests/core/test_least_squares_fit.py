"""Least-squares vertex baking (core/bake/least_squares_fit.py, fit_bake.py): the CG solve against a dense
lstsq, exact reproduction of transfer linear over each triangle, hard edges, the ray budget, a real bake."""

import numpy as np
import pytest

from shprt_addon.core.bake.fit_bake import (DEFAULT_PULLS, MIN_FIT_SAMPLES, FitSettings, bake_mesh_transfer,
                                            least_squares_sample_plan)
from shprt_addon.core.bake.least_squares_fit import LeastSquaresSystem, NotConverged, conjugate_gradient
from shprt_addon.core.bake.surface_error import measure_surface_error
from shprt_addon.core.bake.trace_points import choose_sample_points
from shprt_addon.core.bake.transfer import TransferSettings, bake_transfer
from shprt_addon.core.sampling.surface_points import area_uniform_points, interpolate_on_triangles, triangle_areas
from shprt_addon.core.sh.convolution import clamped_cosine_coefficients
from shprt_addon.raytrace.embree_occluder import EmbreeOccluder
from shprt_addon.raytrace.triangle_scene import TriangleScene
from shprt_addon.reference.dense_least_squares import dense_least_squares

#: The CG stops at a relative residual of 1e-8 (CG_RELATIVE_RESIDUAL); on these meshes
#: (Jacobi-scaled condition number below ~1e3) the solution is then within 1e-6 of the
#: exact one, relative to its size (2e-8 observed on the linear known answer).
SOLVE_RTOL = 1e-6

#: The roof scene's best fit is 20 % below the point bake's surface error; the fit at
#: equal rays must get at least half of that.
LEAST_SQUARES_GAIN_UNDER_ROOF = 0.9


class Mesh:
    """MeshArrays' names: one corner per triangle corner, corner normals given."""

    def __init__(self, positions, triangles, corner_normals):
        self.positions = np.asarray(positions, float)
        self.triangles = np.asarray(triangles, np.int64)
        self.triangle_corners = np.arange(self.triangles.size).reshape(-1, 3)
        self.corner_vertices = self.triangles.ravel()
        self.corner_normals = np.asarray(corner_normals, float)


def jittered_grid(n=5, seed=0, tiny=True):
    """(positions, triangles) of an n x n grid of quads in z = 0, jittered; one sliver triangle if tiny."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(0, 1, n + 1)
    x, y = np.meshgrid(xs, xs)
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    v[:, :2] += rng.uniform(-0.2, 0.2, (v.shape[0], 2)) / n
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    t = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    if tiny:         # a vertex on a sliver of area ~1e-6 of the grid: it gets no samples
        v = np.vstack([v, v[0] + [1e-3, -1e-3, 0]])
        t = np.vstack([t, [[0, v.shape[0] - 1, 1]]])
    return v, t


def synthetic_system(v, t, unknowns_of_corner, samples=200, pull=0.1, seed=0):
    tri, bary = area_uniform_points(v, t, samples, seed)
    areas = triangle_areas(v, t)
    weights = np.full(samples, areas.sum() / samples)
    unknowns = int(unknowns_of_corner.max()) + 1
    return LeastSquaresSystem(unknowns, unknowns_of_corner, areas, tri, bary, weights, pull), tri, bary, weights


@pytest.mark.parametrize("pull", [0.0, 0.1, 1.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_cg_solve_agrees_with_dense_lstsq(pull, seed):
    """Random sample and vertex values, a sliver with no samples, two corners with no value (-1)."""
    v, t = jittered_grid(4, seed)
    corners = t.copy()
    corners[3, 1] = corners[7, 2] = -1
    system, tri, bary, w = synthetic_system(v, t, corners, samples=150, pull=pull, seed=seed)
    rng = np.random.default_rng(seed)
    f, fv = rng.normal(size=(150, 9)), rng.normal(size=(system.unknowns, 9))
    x, iterations = conjugate_gradient(system, system.right_hand_side(f, fv))
    dense = dense_least_squares(system.unknowns, corners, triangle_areas(v, t), tri, bary, w, pull, f, fv)
    np.testing.assert_allclose(x, dense, rtol=0, atol=SOLVE_RTOL * np.abs(dense).max())
    assert 0 < iterations < 1000
    np.testing.assert_allclose(system.dense(), system.dense().T, atol=1e-15)


def test_transfer_linear_over_each_triangle_is_reproduced_exactly():
    """Values x* at the vertices, samples taking the blend of x*: x* is the minimiser (both terms zero)."""
    v, t = jittered_grid(6, 3)
    system, tri, bary, _ = synthetic_system(v, t, t, samples=300, pull=0.1)
    truth = np.random.default_rng(3).normal(size=(system.unknowns, 9))
    x, _ = conjugate_gradient(system, system.right_hand_side(interpolate_on_triangles(truth, t, tri, bary), truth))
    np.testing.assert_allclose(x, truth, rtol=0, atol=SOLVE_RTOL * np.abs(truth).max())


def test_hard_edge_keeps_its_discontinuity():
    """Two triangles sharing an edge, each corner its own unknown (a crease): values that jump across the
    edge are reproduced; with shared unknowns (smooth) the same data is blended."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.]])
    t = np.array([[0, 1, 2], [1, 3, 2]])
    per_corner = np.arange(6).reshape(2, 3)
    system, tri, bary, _ = synthetic_system(v, t, per_corner, samples=100)
    truth = np.zeros((6, 1))
    truth[:3] = 1.0
    x, _ = conjugate_gradient(system, system.right_hand_side(interpolate_on_triangles(truth, per_corner, tri, bary),
                                                             truth))
    np.testing.assert_allclose(x, truth, atol=SOLVE_RTOL)
    smooth, *_ = synthetic_system(v, t, t, samples=100)
    fv = np.array([[1.0], [0.5], [0.5], [0.0]])
    blended = interpolate_on_triangles(truth, per_corner, tri, bary)
    y, _ = conjugate_gradient(smooth, smooth.right_hand_side(blended, fv))
    assert 0.05 < y[1, 0] < 0.95 and 0.05 < y[2, 0] < 0.95


def test_cg_refuses_to_run_forever():
    v, t = jittered_grid(3, 0, tiny=False)
    system, *_ = synthetic_system(v, t, t, samples=50)
    with pytest.raises(NotConverged):
        conjugate_gradient(system, np.ones((system.unknowns, 1)), max_iterations=1)


@pytest.mark.parametrize("points,rays,divisor,per_sample", [(10, 256, 8, 8), (8, 16, 8, 8), (5, 1, 8, 8),
                                                          (70001, 100, 3, 8), (5000, 64, 8, 0.5)])
def test_sample_plan_is_one_sample_per_8_points_at_a_rays_eighth_and_at_least_512_then_7_per_point(points, rays, divisor,
                                                                                    per_sample):
    fit = FitSettings("least-squares", ray_divisor=divisor, points_per_sample=per_sample)
    rays_each, first, most = least_squares_sample_plan(points, rays, fit)
    assert rays_each == max(1, rays // divisor)
    assert first == max(MIN_FIT_SAMPLES, -(-points // per_sample) if per_sample >= 1 else points * 2)
    assert most == max(first, 7 * points)                         # stage 2: 7 per traced point in all
    assert least_squares_sample_plan(0, rays, fit)[1:] == (0, 0)


def flat_cube():
    """A closed, flat-shaded unit cube: 12 triangles, each corner its face's normal."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = [((0, 1, 3, 2), (-1, 0, 0)), ((4, 6, 7, 5), (1, 0, 0)), ((0, 4, 5, 1), (0, -1, 0)),
             ((2, 3, 7, 6), (0, 1, 0)), ((0, 2, 6, 4), (0, 0, -1)), ((1, 5, 7, 3), (0, 0, 1))]
    t = np.array([tri for (a, b, c, d), _ in faces for tri in ((a, b, c), (a, c, d))])
    n = np.array([normal for _, normal in faces for _ in range(6)], float)
    return Mesh(v, t, n)


def test_least_squares_bake_of_a_convex_flat_cube_is_exact():
    """A convex cube's faces see the open hemisphere of their normal: the transfer is constant on each face,
    and exact whatever the rays (transfer.py's estimator); the fit (forced: held_out=False) reproduces it per
    corner (CORNER domain). With the held-out choice the point values tie with the fit and are kept."""
    mesh = flat_cube()
    samples = choose_sample_points(mesh.positions, mesh.corner_vertices, mesh.corner_normals)
    assert samples.domain == 'CORNER'
    occluder = EmbreeOccluder(TriangleScene(mesh.positions, mesh.triangles))
    settings = TransferSettings(bands=3, rays=64)
    forced = FitSettings("least-squares", held_out=False)
    result = bake_mesh_transfer(mesh, samples, occluder, settings, forced)
    expected = clamped_cosine_coefficients(samples.normals, 3)
    np.testing.assert_allclose(result.per_point, expected, rtol=0, atol=SOLVE_RTOL)
    details = result.details
    assert details["fit_choice"] == "least-squares" and details["fit_samples"] == MIN_FIT_SAMPLES
    assert result.rays == samples.positions.shape[0] * 64 + MIN_FIT_SAMPLES * 8     # the point bake + samples
    again = bake_mesh_transfer(mesh, samples, occluder, settings, forced)
    assert np.array_equal(again.per_point, result.per_point)
    chosen = bake_mesh_transfer(mesh, samples, occluder, settings, FitSettings("least-squares"))
    assert chosen.details["fit_choice"] == "point"
    np.testing.assert_allclose(chosen.per_point, expected, rtol=0, atol=SOLVE_RTOL)


def test_least_squares_lowers_the_surface_error_under_a_roof():
    """A 2 x 2 plane under a small roof: the vertices miss the shadow, the fit's surface samples see it.
    At equal rays the least-squares surface AO error must be below the point bake's (0.126 against 0.152
    here; 9 vertices cannot follow the shadow's shape, and the best fit at 4096 x 64 rays reaches 0.122)."""
    plane_v = np.array([[x, y, 0.0] for y in (-2, 0, 2) for x in (-2, 0, 2)])
    i = np.arange(9).reshape(3, 3)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    plane_t = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    plane = Mesh(plane_v, plane_t, np.tile([0, 0, 1.0], (plane_t.size, 1)))
    roof = np.array([[-0.8, -0.8, 0.3], [0.8, -0.8, 0.3], [0.8, 0.8, 0.3], [-0.8, 0.8, 0.3]])
    occluder = EmbreeOccluder(TriangleScene(np.vstack([plane_v, roof]),
                                            np.vstack([plane_t, [[9, 10, 11], [9, 11, 12]]])))
    samples = choose_sample_points(plane.positions, plane.corner_vertices, plane.corner_normals)
    settings = TransferSettings(bands=3, rays=256)
    errors = {}
    for fit in ("point", "least-squares"):
        result = bake_mesh_transfer(plane, samples, occluder, settings, FitSettings(fit))
        assert result.details.get("fit_choice", "point") == ("point" if fit == "point" else "least-squares")
        values = result.per_point
        errors[fit] = measure_surface_error(plane, samples.domain, values[samples.element_to_point], occluder,
                                            3, 0, 2000, 1024)["ao_rms"]
    assert errors["least-squares"] < LEAST_SQUARES_GAIN_UNDER_ROOF * errors["point"], errors


def test_least_squares_bake_is_the_same_in_one_thread_or_two():
    """Tracing is chunk-invariant (transfer.py) and the solve's sums run in a fixed order: bit-identical."""
    v, t = jittered_grid(6, 5, tiny=False)
    v[:, 2] = 0.3 * np.sin(4 * v[:, 0]) * np.cos(3 * v[:, 1])          # a bumpy, self-shadowing sheet
    mesh = Mesh(v, t, np.tile([0, 0, 1.0], (t.size, 1)))
    samples = choose_sample_points(mesh.positions, mesh.corner_vertices, mesh.corner_normals)
    occluder = EmbreeOccluder(TriangleScene(v, t))
    settings = TransferSettings(bands=3, rays=64, seed=7)
    one = bake_mesh_transfer(mesh, samples, occluder, settings, FitSettings("least-squares"), workers=1)
    two = bake_mesh_transfer(mesh, samples, occluder, settings, FitSettings("least-squares"), workers=2)
    assert np.array_equal(one.per_point, two.per_point)


def test_a_vertex_of_high_valence_uses_the_tables_tail_and_agrees_with_dense():
    """A fan of 40 triangles round one vertex: its row has 41 entries, beyond the product's table width."""
    from shprt_addon.core.bake.least_squares_fit import ELL_WIDTH
    ring = 40
    angles = np.linspace(0, 2 * np.pi, ring, endpoint=False)
    v = np.vstack([[0, 0, 0], np.stack([np.cos(angles), np.sin(angles), np.zeros(ring)], 1)])
    t = np.array([[0, 1 + i, 1 + (i + 1) % ring] for i in range(ring)])
    system, tri, bary, w = synthetic_system(v, t, t, samples=400, pull=0.1)
    assert ring + 1 > ELL_WIDTH and system._tail[0].size > 0
    rng = np.random.default_rng(4)
    f, fv = rng.normal(size=(400, 9)), rng.normal(size=(system.unknowns, 9))
    x, _ = conjugate_gradient(system, system.right_hand_side(f, fv))
    dense = dense_least_squares(system.unknowns, t, triangle_areas(v, t), tri, bary, w, 0.1, f, fv)
    np.testing.assert_allclose(x, dense, rtol=0, atol=SOLVE_RTOL * np.abs(dense).max())


# --------------------------------------------------------------------------- the held-out choice

#: Noise on the synthetic samples below (the vertices are exact): the fit can only add it.
SAMPLE_NOISE = 0.05

#: The strongest candidate pull (256) holds the fit to the traced values within ~1e-4 of their
#: held-out score: a score ratio within this of 1 is a tie, not a gain.
HELD_OUT_TIE = 1e-3


@pytest.mark.parametrize("folds", [2, 1])
def test_held_out_choice_keeps_the_point_values_where_the_samples_add_only_noise(folds):
    """Transfer linear over each triangle, the vertices traced exactly, the samples noisy: interpolating the
    vertices is already exact, so any fit is worse on held-out samples and the point values must be kept."""
    from shprt_addon.core.bake.held_out_choice import choose_fit
    from shprt_addon.core.bake.least_squares_fit import SampledProblem
    v, t = jittered_grid(12, 2, tiny=False)
    truth = np.random.default_rng(2).normal(size=(v.shape[0], 9))
    tri, bary = area_uniform_points(v, t, 2000, 5)
    noisy = interpolate_on_triangles(truth, t, tri, bary) + SAMPLE_NOISE * np.random.default_rng(9).normal(
        size=(2000, 9))
    choice = choose_fit(SampledProblem(v.shape[0], t, triangle_areas(v, t), tri), triangle_areas(v, t), t, tri, bary,
                        noisy, truth, DEFAULT_PULLS, folds=folds)
    assert choice.pull is None, choice.scores
    fits = [value for label, value in choice.figures().items() if label.startswith("beta")]
    # The strongest pull is the point values to within 1e-3; the walk stops at the first that is worse.
    assert min(fits) > 1 - HELD_OUT_TIE and max(fits) > 1.0, choice.scores


@pytest.mark.parametrize("folds", [2, 1])
def test_held_out_choice_takes_the_fit_where_the_vertices_miss_a_shadow(folds):
    """A coarse square whose four corners are traced unshadowed (1) while a disc inside it is dark (0): the
    samples see the disc, the vertices do not, so the fit wins on held-out samples by far."""
    from shprt_addon.core.bake.held_out_choice import choose_fit
    from shprt_addon.core.bake.least_squares_fit import SampledProblem
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.]])
    t = np.array([[0, 1, 3], [0, 3, 2]])
    tri, bary = area_uniform_points(v, t, 600, 1)
    points = np.einsum("nc,ncd->nd", bary, v[t[tri]])
    dark = np.linalg.norm(points[:, :2] - 0.5, axis=1) < 0.35
    values = np.where(dark, 0.0, 1.0)[:, None] * np.ones((1, 4))
    choice = choose_fit(SampledProblem(4, t, triangle_areas(v, t), tri), triangle_areas(v, t), t, tri, bary, values,
                        np.ones((4, 4)), DEFAULT_PULLS, folds=folds)
    assert choice.pull is not None and choice.figures()[f"beta {choice.pull:g}"] < 0.9, choice.scores


def test_least_squares_that_does_not_pay_returns_the_point_bake_bit_for_bit():
    """A convex cube (exact at any rays: nothing to gain) through the bake: the held-out choice keeps the
    point values, identical to --fit point's, and the extra rays are the pilot's only."""
    mesh = flat_cube()
    samples = choose_sample_points(mesh.positions, mesh.corner_vertices, mesh.corner_normals)
    occluder = EmbreeOccluder(TriangleScene(mesh.positions, mesh.triangles))
    settings = TransferSettings(bands=3, rays=32, seed=3)
    point = bake_mesh_transfer(mesh, samples, occluder, settings, FitSettings("point"))
    fitted = bake_mesh_transfer(mesh, samples, occluder, settings, FitSettings("least-squares"))
    assert fitted.details["fit_choice"] == "point" and fitted.details["fit_pull"] is None
    assert np.array_equal(point.per_point, fitted.per_point)
    assert fitted.rays == point.rays + MIN_FIT_SAMPLES * (32 // 8)


@pytest.mark.parametrize("settings", [dict(pulls=()), dict(pulls=(0.0,)), dict(pulls=(float("nan"),)),
                                      dict(ray_divisor=0), dict(ray_divisor=1.5), dict(points_per_sample=0),
                                      dict(points_per_sample=1e-3), dict(samples_per_point=0),
                                      dict(samples_per_point=100), dict(more_min_gain=float("nan")),
                                      dict(fit="cubic")])
def test_bad_fit_settings_are_refused(settings):
    with pytest.raises(ValueError):
        FitSettings(**{"fit": "least-squares", **settings})


def test_a_clear_gain_takes_the_second_stage_of_samples_and_lowers_the_surface_error():
    """A 10 x 10 grid (121 vertices) under a low roof whose shadow edges cross its triangles: the first 512
    samples show the fit gaining, so the fit traces up to 7 samples per vertex in all, chooses again, and its
    surface error at the same rays per vertex falls below the point bake's (0.085 against 0.102 here)."""
    n = 10
    xs = np.linspace(-2, 2, n + 1)
    x, y = np.meshgrid(xs, xs)
    plane_v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel()
    plane_t = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    plane = Mesh(plane_v, plane_t, np.tile([0, 0, 1.0], (plane_t.size, 1)))
    roof = np.array([[-0.75, -0.65, 0.05], [0.65, -0.75, 0.05], [0.75, 0.65, 0.05], [-0.65, 0.75, 0.05]])
    count = plane_v.shape[0]
    occluder = EmbreeOccluder(TriangleScene(np.vstack([plane_v, roof]),
                                            np.vstack([plane_t, [[count, count + 1, count + 2],
                                                                 [count, count + 2, count + 3]]])))
    samples = choose_sample_points(plane.positions, plane.corner_vertices, plane.corner_normals)
    settings = TransferSettings(bands=3, rays=256)
    point = bake_mesh_transfer(plane, samples, occluder, settings, FitSettings("point"))
    fitted = bake_mesh_transfer(plane, samples, occluder, settings, FitSettings("least-squares"))
    assert fitted.details["fit_choice"] == "least-squares" and fitted.details["fit_samples"] == 7 * count
    assert fitted.rays == point.rays + 7 * count * 32
    errors = [measure_surface_error(plane, samples.domain, r.per_point[samples.element_to_point], occluder,
                                    3, 0, 2000, 1024)["ao_rms"] for r in (point, fitted)]
    assert errors[1] < LEAST_SQUARES_GAIN_UNDER_ROOF * errors[0], errors


def test_a_pattern_of_the_sampled_triangles_only_gives_the_same_matrix_and_solve():
    """Few samples on a fine grid: a pattern of only the triangles holding samples (the fit's, for speed) has the
    same matrix as the pattern of every triangle (the others add nothing but the pull), and the same solution."""
    from shprt_addon.core.bake.least_squares_fit import SparsePattern
    v, t = jittered_grid(10, 4, tiny=False)
    tri, bary = area_uniform_points(v, t, 30, 2)
    areas = triangle_areas(v, t)
    weights = np.full(30, areas.sum() / 30)
    sampled = np.zeros(len(t), bool)
    sampled[tri] = True
    small = SparsePattern(v.shape[0], np.where(sampled[:, None], t, -1))
    full = LeastSquaresSystem(v.shape[0], t, areas, tri, bary, weights, 0.5)
    sparse = LeastSquaresSystem(v.shape[0], t, areas, tri, bary, weights, 0.5, pattern=small)
    assert small.entries < full.pattern.entries
    np.testing.assert_array_equal(sparse.dense(), full.dense())
    rng = np.random.default_rng(1)
    f, fv = rng.normal(size=(30, 4)), rng.normal(size=(v.shape[0], 4))
    x, _ = conjugate_gradient(full, full.right_hand_side(f, fv), start=fv)
    y, _ = conjugate_gradient(sparse, sparse.right_hand_side(f, fv), start=fv)
    np.testing.assert_allclose(y, x, rtol=0, atol=SOLVE_RTOL * np.abs(x).max())


def test_reduced_problem_solves_like_the_whole_mesh():
    """Few samples on a fine grid, one corner with no value: solving only the unknowns the sampled triangles touch
    (the others keep their traced values, which is their exact solution) agrees with the whole system's solve."""
    from shprt_addon.core.bake.least_squares_fit import SampledProblem
    v, t = jittered_grid(10, 6, tiny=False)
    corners = t.copy()
    corners[5, 2] = -1
    tri, bary = area_uniform_points(v, t, 25, 3)
    areas = triangle_areas(v, t)
    weights = np.full(25, areas.sum() / 25)
    rng = np.random.default_rng(2)
    f, fv = rng.normal(size=(25, 9)), rng.normal(size=(v.shape[0], 9))
    whole = LeastSquaresSystem(v.shape[0], corners, areas, tri, bary, weights, 0.3)
    x, _ = conjugate_gradient(whole, whole.right_hand_side(f, fv), start=fv)
    problem = SampledProblem(v.shape[0], corners, areas, tri)
    assert problem.active.shape[0] < v.shape[0] / 2
    y, _ = problem.solve(problem.system(tri, bary, weights, 0.3), f, fv)
    np.testing.assert_allclose(y, x, rtol=0, atol=SOLVE_RTOL * np.abs(x).max())
    untouched = np.setdiff1d(np.arange(v.shape[0]), problem.active)
    assert np.array_equal(y[untouched], fv[untouched])


def test_traced_values_given_are_not_traced_again_and_give_the_same_fit():
    """A caller that has the point bake already (a bounce gather's direct part) passes it: the fit is the same
    bits, and the rays are the samples' only."""
    v, t = jittered_grid(6, 5, tiny=False)
    v[:, 2] = 0.3 * np.sin(4 * v[:, 0]) * np.cos(3 * v[:, 1])
    mesh = Mesh(v, t, np.tile([0, 0, 1.0], (t.size, 1)))
    samples = choose_sample_points(mesh.positions, mesh.corner_vertices, mesh.corner_normals)
    occluder = EmbreeOccluder(TriangleScene(v, t))
    settings = TransferSettings(bands=3, rays=64, seed=2)
    forced = FitSettings("least-squares", held_out=False)
    whole = bake_mesh_transfer(mesh, samples, occluder, settings, forced)
    point = bake_mesh_transfer(mesh, samples, occluder, settings, FitSettings("point"))
    calls = []

    def watched(positions, *args, **kwargs):
        calls.append(positions.shape[0])
        return bake_transfer(positions, *args, **kwargs)

    given = bake_mesh_transfer(mesh, samples, occluder, settings, forced, trace=watched,
                               traced_values=point.per_point)
    assert np.array_equal(given.per_point, whole.per_point)
    assert calls == [given.details["fit_samples"]] and given.rays == whole.rays - point.rays


def test_a_system_given_another_pull_is_the_same_bits_as_one_assembled_with_it():
    """The held-out choice assembles each fold's samples once and changes only the pull (with_pull, data_side):
    the matrix, its product and the right-hand side are the same bits as a system built with that pull."""
    v, t = jittered_grid(6, 3)
    base, tri, bary, weights = synthetic_system(v, t, t, samples=300, pull=4.0, seed=5)
    fresh = LeastSquaresSystem(base.unknowns, t, triangle_areas(v, t), tri, bary, weights, 0.25)
    other = base.with_pull(0.25)
    rng = np.random.default_rng(2)
    f, fv = rng.normal(size=(300, 4)), rng.normal(size=(base.unknowns, 4))
    np.testing.assert_array_equal(other.dense(), fresh.dense())
    np.testing.assert_array_equal(other.apply(fv), fresh.apply(fv))
    np.testing.assert_array_equal(other.right_hand_side(None, fv, other.data_side(f)), fresh.right_hand_side(f, fv))
    assert not np.array_equal(base.dense(), fresh.dense())          # the pull did change: 4 is not 0.25
    np.testing.assert_array_equal(base.right_hand_side(f, fv), LeastSquaresSystem(
        base.unknowns, t, triangle_areas(v, t), tri, bary, weights, 4.0).right_hand_side(f, fv))


@pytest.mark.parametrize("sampled_share", [1.0, 0.3])
def test_the_patterns_entries_are_np_unique_of_every_corner_pair(sampled_share):
    """The pattern sorts one key per edge instead of all 9 corner pairs per triangle: its entries and each term's
    entry are exactly np.unique's of all the pairs and the diagonal (the slow, obvious way), also with some
    triangles unsampled (-1 corners) and a sliver vertex."""
    from shprt_addon.core.bake.least_squares_fit import SparsePattern
    v, t = jittered_grid(7, 6)
    rng = np.random.default_rng(3)
    corners = np.where((rng.uniform(size=len(t)) < sampled_share)[:, None], t, -1)
    pattern = SparsePattern(v.shape[0], corners)
    u = v.shape[0]
    padded = np.where(corners >= 0, corners, u)
    rows, columns = np.repeat(padded, 3, axis=1).ravel(), np.tile(padded, (1, 3)).ravel()
    keep = (rows < u) & (columns < u)
    unique, inverse = np.unique(np.concatenate([rows[keep] * u + columns[keep], np.arange(u) * (u + 1)]),
                                return_inverse=True)
    np.testing.assert_array_equal(pattern.rows * u + pattern.columns, unique)
    np.testing.assert_array_equal(pattern.inverse, inverse.ravel())
    assert pattern.entries == unique.shape[0]

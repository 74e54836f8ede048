"""Whether a least-squares fit pays on one mesh, and with which pull: held-out surface samples. No bpy use.

A least-squares fit (core/bake/least_squares_fit.py) sees between the vertices, but its
surface samples carry fewer rays than a vertex, so its data are noisier: on a low-poly
mesh whose shadows fall between the vertices it wins, on a dense mesh whose transfer is
nearly linear across each triangle it loses (docs/NOTES-surface.md). Which of the two a
mesh is cannot be read from its geometry alone (it depends on where its shadows fall), so
it is measured: 2-fold cross-validation on the fit's own surface samples.

The samples are split by index parity (they are stratified along the cumulative
area, so each half covers the surface evenly); with folds=1 (a large set) only the even
half is held out, at half the solves. For each half h and each candidate pull
beta, the fit is solved from the traced vertex values and the *other* half's samples,
and scored on h's samples: r_s = sum over the first HELD_OUT_COEFFICIENTS coefficients of
(interpolated fit at s - sample value at s)^2. The point bake (the traced vertex values,
interpolated) is scored on the same samples. A held-out sample's noise is independent of
both candidates, so its variance adds the same amount to both scores: the difference of
the mean scores estimates the difference of the surface errors (the integrated squared
error of the interpolated transfer, in the SH L2 norm). The fit is kept only when its
mean score beats the point bake's by more than HELD_OUT_MARGIN standard errors of the
paired differences; otherwise the mesh keeps its point values, so in expectation the
result is not worse than the point bake (up to the selection noise the margin is there for). The final fit uses twice as many samples as each
fold's, so the estimate is, if anything, pessimistic.

The candidate pulls are LeastSquaresSystem's beta (the pull of an unknown towards its
traced value, relative to the weight of the surface samples over its lumped area), the
same number in the folds and in the final fit. With beta fixed, the samples' weights w_s =
area / n estimate one integral however many there are, so the final fit, with more samples
than a fold's, minimises the same objective with less noise: it does at least as well as
the folds measured, in expectation. They are tried from the strongest pull down (a dense
mesh stops after two or three, a coarse one walks further), stopping at the first that
scores worse than the best so far.
"""

import numpy as np

from ..sampling.surface_points import interpolate_on_triangles


#: The coefficients scored: bands 0 and 1 (AO and the directional part a light's irradiance
#: mostly reads). Band 2's noise and misfit are assumed to follow the same geometry (not
#: measured separately), and solving 4 columns instead of 9 keeps the folds' solves cheap.
HELD_OUT_COEFFICIENTS = 4

#: The folds' solves stop at this relative residual: the scores need a few digits, not the
#: final fit's float32 precision (CG starts at the traced values, already close).
HELD_OUT_RELATIVE_RESIDUAL = 1e-4

#: The fit must beat the point bake by this many standard errors of the paired score
#: differences. Not 1: the best of up to 9 pulls is picked on the same samples, and the scores
#: are means of squares of few-ray estimates (heavy-tailed), so a gain of 1-2 standard errors is
#: often the folds' noise (docs/NOTES-surface.md: Suzanne subdivided twice at 16 rays, a 1.3-SE
#: "gain" that raised the surface error 5 %); the low-poly meshes' real gains are 3.5-6 SE.
HELD_OUT_MARGIN = 3.0


class HeldOutChoice:
    """The outcome: pull (beta chosen, or None: keep the point values), best (the best-scoring beta, chosen
    or not), scores {label: mean}, the standard error of the best fit's paired score differences, and
    gain: 1 - (best fit's score) / (point's score)."""

    def __init__(self, pull, scores, standard_error, gain=0.0, best=None):
        self.pull, self.scores, self.standard_error, self.gain = pull, scores, standard_error, gain
        self.best = best

    def figures(self):
        """A JSON-ready summary: the mean held-out scores and the standard error, relative to the point bake's."""
        base = self.scores["point"]
        figures = {label: (score / base if base > 0 else None) for label, score in self.scores.items()}
        figures["standard_error"] = self.standard_error / base if base > 0 else None
        return figures


def choose_fit(problem, triangle_areas, triangle_unknowns, sample_triangle, sample_barycentric, sample_values,
               traced, pulls, folds=2):
    """HeldOutChoice from the fit's surface samples.

    problem : least_squares_fit.SampledProblem of the mesh and these samples.
    triangle_areas : (t,) float; triangle_unknowns : (t, 3) int (-1: no value).
    sample_triangle (n,) int, sample_barycentric (n, 3), sample_values (n, k): the samples.
    traced : (U, k) the unknowns' traced values.
    pulls : candidate betas > 0, tried in this order (strongest first) until one scores worse than the best.
    folds : 2 (each half held out in turn) or 1 (the even samples held out, the odd ones fitted: half
        the solves, for a sample set large enough that half of it scores well).
    """
    columns = min(HELD_OUT_COEFFICIENTS, traced.shape[1])
    f = np.ascontiguousarray(np.asarray(sample_values, dtype=np.float64)[:, :columns])          # (n, columns)
    fv = np.ascontiguousarray(np.asarray(traced, dtype=np.float64)[:, :columns])
    count = f.shape[0]
    areas = np.asarray(triangle_areas, dtype=np.float64)
    sample_triangle = np.asarray(sample_triangle, dtype=np.int64)
    sample_barycentric = np.asarray(sample_barycentric, dtype=np.float64)
    # Half h is the samples of index parity h (slice h::2: the same samples in the same order as a parity mask);
    # it is held out while the other parity is fitted. The scored samples: every one with two folds, the even
    # ones with one.
    halves = [(slice(1 - half, None, 2), slice(half, None, 2)) for half in range(int(folds))]
    scored = slice(None) if int(folds) == 2 else slice(0, None, 2)
    if count < 2:
        point_scores = np.sum((interpolate_on_triangles(fv, triangle_unknowns, sample_triangle, sample_barycentric)
                               - f) ** 2, axis=1)
        return HeldOutChoice(None, {"point": float(point_scores.mean()) if count else 0.0}, 0.0)
    # The point values are scored on the scored samples only (with one fold, half of them): the same numbers.
    point_scores = np.sum((interpolate_on_triangles(fv, triangle_unknowns, sample_triangle[scored],
                                                    sample_barycentric[scored]) - f[scored]) ** 2, axis=1)
    # Each fold's system and right-hand side without the pull, assembled once: the pulls differ only on the
    # matrix's diagonal and by the pull's term of the right-hand side (LeastSquaresSystem.with_pull).
    folds_data = []
    for train, test in halves:
        trained = sample_triangle[train].shape[0]
        weights = np.full(trained, float(areas.sum()) / trained)
        system = problem.system(sample_triangle[train], sample_barycentric[train], weights, pulls[0])
        # The test samples' corners and weights, gathered once, and the scoring done coefficient by coefficient
        # ((columns, m) rows: numpy sums a short axis of (m, columns) slowly): interpolate_on_triangles' sum and
        # the squares' sum over the columns, term for term, in the same order, so the same bits.
        elements = np.asarray(triangle_unknowns, dtype=np.int64)[sample_triangle[test]].T            # (3, m)
        present = elements >= 0
        blend = (np.ascontiguousarray(np.where(present, elements, 0)),
                 np.ascontiguousarray(np.where(present, sample_barycentric[test].T, 0.0)))           # (3, m)
        folds_data.append((system, system.data_side(np.ascontiguousarray(f[train])), test, blend,
                           np.ascontiguousarray(f[test].T)))                                          # (columns, m)
    fit_scores = {}
    for pull in pulls:
        scores_of_pull = np.zeros(count)
        for base, data_side, test, (elements, weights), f_test in folds_data:
            system = base if pull == base.pull else base.with_pull(pull)
            x, _ = problem.solve(system, None, fv, tolerance=HELD_OUT_RELATIVE_RESIDUAL, data_side=data_side)
            x = np.ascontiguousarray(x.T)                                                              # (columns, U)
            predicted = np.zeros(f_test.shape)                                                         # (columns, m)
            for corner in range(3):                                    # b0 x0 + b1 x1 + b2 x2, in that order
                predicted += weights[corner] * x[:, elements[corner]]
            difference = predicted - f_test
            squares = difference[0] * difference[0]
            for column in range(1, difference.shape[0]):
                squares += difference[column] * difference[column]
            scores_of_pull[test] = squares
        scores_of_pull = scores_of_pull[scored]
        if fit_scores and scores_of_pull.mean() > min(s.mean() for s in fit_scores.values()):
            fit_scores[pull] = scores_of_pull
            break                                          # past the best: weaker pulls only get worse
        fit_scores[pull] = scores_of_pull
    scores = {"point": float(point_scores.mean())}
    scores.update({f"beta {pull:g}": float(s.mean()) for pull, s in fit_scores.items()})
    best = min(fit_scores, key=lambda pull: fit_scores[pull].mean())
    difference = fit_scores[best] - point_scores
    standard_error = float(difference.std() / np.sqrt(difference.shape[0]))
    chosen = best if difference.mean() + HELD_OUT_MARGIN * standard_error < 0 else None
    gain = 1.0 - fit_scores[best].mean() / scores["point"] if scores["point"] > 0 else 0.0
    return HeldOutChoice(chosen, scores, standard_error, float(gain), best)

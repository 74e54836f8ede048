"""SH projections of spherical caps: uniform (sun, point) and weighted (spot). No bpy use.

A uniform cap of half-angle alpha about +z has only zonal coefficients
z_l = 2 pi K_l0 integral_{cos alpha}^{1} P_l(t) dt, and the closed form of that integral is
(P_{l-1}(cos alpha) - P_{l+1}(cos alpha)) / (2l + 1) for l >= 1 (1 - cos alpha for l = 0).
That difference cancels badly for small caps, so :func:`cap_zonal` integrates the polynomial
P_l with Gauss-Legendre nodes in s = 1 - t over [0, 2 sin^2(alpha/2)] instead: exact for
polynomials (bands nodes are more than enough), and with no cancellation down to alpha = 0.
The closed form is :func:`cap_zonal_closed_form`; the tests hold the two together.

A zonal function g(w.d) about the direction d has coefficients
sqrt(4 pi / (2l+1)) g_l Y_lm(d) (Sloan 2008, "Stupid SH Tricks", zonal harmonics rotation):
:func:`zonal_towards`.
"""

import math

import numpy as np

from ..bands import band_of_each_coeff, check_bands
from ..sh.basis import normalise_directions, sh_basis
from ..sh.legendre import sh_normalisation

#: Gauss-Legendre nodes in the cap's polar angle per piece, for weighted caps: the integrand
#: is smooth on each piece (the spot's corners are split at), a polynomial of low degree in
#: sin and cos times the spot's smoothstep, so 24 nodes integrate it to ~1e-12.
THETA_NODES = 24
#: The azimuth around a weighted cap's axis: Gauss-Legendre panels between the azimuths where
#: the polar integral has kinks (where a spot's edge meets the cap's rim, or touches a meridian:
#: _azimuth_kinks), each cut into pieces no wider than 2 pi / PHI_PANELS of PHI_GAUSS nodes. A
#: uniform rule of 256 azimuths across those kinks left 1.4e-3 of the DC on a scaled spot's hard
#: edge (docs/NOTES-lights.md); the panels are smooth inside, so the error is that of the nodes.
PHI_PANELS = 32
PHI_GAUSS = 8
#: Azimuths searched for the kinks' sign changes, and the bisection steps that refine each.
KINK_SEARCH = 1024
KINK_BISECTIONS = 48


def legendre_polynomials(t, bands):
    """(bands, n) float64: P_0 .. P_{bands-1} at (n,) points t (Bonnet's recurrence)."""
    t = np.asarray(t, dtype=np.float64)
    out = np.empty((max(bands, 2), t.size))
    out[0] = 1.0
    out[1] = t
    for l in range(2, bands):
        out[l] = ((2 * l - 1) * t * out[l - 1] - (l - 1) * out[l - 2]) / l
    return out[:bands]


def cap_zonal(half_angle, bands):
    """(bands,) float64: zonal coefficients z_l of the indicator of a cap about +z.

    half_angle in [0, pi]; 0 gives zeros (a cap of no solid angle)."""
    bands = check_bands(bands)
    if not 0.0 <= half_angle <= math.pi:
        raise ValueError(f"a cap's half-angle must be within 0..pi, got {half_angle}")
    depth = 2.0 * math.sin(0.5 * half_angle) ** 2          # 1 - cos(alpha), without cancellation
    nodes, weights = np.polynomial.legendre.leggauss(bands + 1)
    s = 0.5 * depth * (nodes + 1.0)
    integrals = legendre_polynomials(1.0 - s, bands) @ (0.5 * depth * weights)
    return np.array([2.0 * math.pi * sh_normalisation(l, 0) * integrals[l] for l in range(bands)])


def cap_zonal_closed_form(half_angle, bands):
    """The same as :func:`cap_zonal` from (P_{l-1} - P_{l+1}) / (2l+1); loses digits for small caps."""
    c = math.cos(half_angle)
    p = legendre_polynomials([c], bands + 1)[:, 0]
    integrals = [1.0 - c] + [(p[l - 1] - p[l + 1]) / (2 * l + 1) for l in range(1, bands)]
    return np.array([2.0 * math.pi * sh_normalisation(l, 0) * integrals[l] for l in range(bands)])


def zonal_towards(zonal, direction):
    """(bands**2,) float64: coefficients of the zonal function ``zonal`` turned to ``direction``.

    zonal : (bands,) z_l about +z. direction : (3,) any non-zero length."""
    zonal = np.asarray(zonal, dtype=np.float64)
    bands = zonal.shape[0]
    d = normalise_directions(direction)
    per_band = np.array([math.sqrt(4.0 * math.pi / (2 * l + 1)) * zonal[l] for l in range(bands)])
    return sh_basis(d, bands)[0] * per_band[band_of_each_coeff(bands)]


def frame_about(axis):
    """(3, 3) float64 rows e1, e2, a: an orthonormal frame whose third row is the unit ``axis``.

    The helper vector is the world axis least aligned with ``axis``, so the frame is well
    conditioned at the poles (straight up and down) too."""
    a = normalise_directions(axis)[0]
    helper = np.zeros(3)
    helper[np.argmin(np.abs(a))] = 1.0
    e1 = np.cross(helper, a)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(a, e1), a])


def _theta_crossings(start, toward, frame, cosines, limit):
    """Polar angles in (0, limit) where a direction on the arc meets the cone of each of ``cosines``.

    The arc is w(theta) = cos(theta) start + sin(theta) toward; the cones are the directions
    whose image u = frame @ w has u_z / |u| = c. With p = frame @ start and q = frame @ toward,
    u_z^2 = c^2 |u|^2 is a quadratic form in (cos, sin):
    A cos^2 + 2 B cos sin + E sin^2 = 0, with A = p_z^2 - c^2 |p|^2, B = p_z q_z - c^2 p.q,
    E = q_z^2 - c^2 |q|^2, that is (A + E) / 2 + R cos(2 theta - delta) = 0 with
    R = hypot((A - E) / 2, B), delta = atan2(B, (A - E) / 2). Squaring also finds the other
    nappe, so only roots where u_z has the sign of c are kept. With ``frame`` a rotation (a round
    cone) |u| = 1 and the roots are those of p_z cos(theta) + q_z sin(theta) = c.
    """
    p, q = frame @ start, frame @ toward
    out = []
    for c in cosines:
        c2 = c * c
        a = p[2] * p[2] - c2 * (p @ p)
        b = p[2] * q[2] - c2 * (p @ q)
        e = q[2] * q[2] - c2 * (q @ q)
        mean, half_gap = 0.5 * (a + e), 0.5 * (a - e)
        r = math.hypot(half_gap, b)
        if not r > 0.0 or abs(mean) > r:
            continue                        # no crossing (or the whole arc lies on the cone)
        delta, spread = math.atan2(b, half_gap), math.acos(-mean / r)
        for twice in (delta - spread, delta + spread):
            for theta in (0.5 * twice + k * math.pi for k in (-2, -1, 0, 1, 2)):
                if not 0.0 < theta < limit:
                    continue
                z = math.cos(theta) * p[2] + math.sin(theta) * q[2]
                if c == 0.0 or (z > 0.0) == (c > 0.0):
                    out.append(theta)
    return out


def azimuth_nodes(breaks):
    """((n,) azimuths, (n,) weights) in [0, 2 pi): Gauss-Legendre pieces between the sorted ``breaks``
    (radians in [0, 2 pi), cyclically; none: the whole circle), no wider than 2 pi / PHI_PANELS, of
    PHI_GAUSS nodes each. The weights sum to 2 pi.

    At a break the polar integral can have a square-root kink (where a spot's edge touches a
    meridian the two crossings merge as sqrt(phi - phi*)), which plain Gauss nodes meet with an
    algebraic error; so the pieces touching a break take phi = phi* + w s^2 (s in [0, 1]), which
    makes sqrt(phi - phi*) dphi = 2 w^1.5 s^2 ds smooth."""
    nodes, weights = np.polynomial.legendre.leggauss(PHI_GAUSS)
    s_nodes, s_weights = 0.5 * (nodes + 1.0), 0.5 * weights          # Gauss on [0, 1]
    widest = 2.0 * math.pi / PHI_PANELS
    edges = sorted(set(float(b) % (2.0 * math.pi) for b in breaks))
    phis, phi_weights = [], []
    if not edges:
        for piece in range(PHI_PANELS):
            phis.append(widest * (piece + s_nodes))
            phi_weights.append(widest * s_weights)
        return np.concatenate(phis), np.concatenate(phi_weights)
    for k, start in enumerate(edges):
        stop = edges[k + 1] if k + 1 < len(edges) else edges[0] + 2.0 * math.pi
        width = stop - start
        pieces = max(2, math.ceil(width / widest - 1e-9))
        step = width / pieces
        for piece in range(pieces):
            if piece == 0:                         # graded towards the break at its start
                phis.append(start + step * s_nodes ** 2)
                phi_weights.append(2.0 * step * s_nodes * s_weights)
            elif piece == pieces - 1:              # ... and towards the one at its end
                phis.append(stop - step * s_nodes ** 2)
                phi_weights.append(2.0 * step * s_nodes * s_weights)
            else:
                phis.append(start + step * (piece + s_nodes))
                phi_weights.append(step * s_weights)
    return np.concatenate(phis) % (2.0 * math.pi), np.concatenate(phi_weights)


def _azimuth_kinks(frame, half_angle, split_frame, cosines):
    """Azimuths (radians) about the cap (``frame``: rows e1, e2, axis) where the polar integral of a
    weight with corners on the cones of ``cosines`` (in ``split_frame``, as _theta_crossings) has a
    kink: where a cone meets the cap's rim, and where it touches a meridian (two crossings of the
    meridian merge: the discriminant of _theta_crossings' quadratic is zero). Sign changes of both
    on KINK_SEARCH azimuths, refined by bisection; a touching without a sign change is not found
    (it leaves the error of the nodes near it)."""
    phi = 2.0 * math.pi * np.arange(KINK_SEARCH) / KINK_SEARCH
    m0, m1, m2 = (split_frame @ frame[k] for k in range(3))       # the frame's axes in the spot's frame
    sin_h, cos_h = math.sin(half_angle), math.cos(half_angle)
    functions = []
    for c in cosines:
        c2 = c * c

        def on_rim(x, c2=c2):
            u = cos_h * m2[None, :] + sin_h * (np.cos(x)[:, None] * m0 + np.sin(x)[:, None] * m1)
            return u[:, 2] ** 2 - c2 * np.sum(u * u, axis=1)

        def touching(x, c2=c2):
            q = np.cos(x)[:, None] * m0 + np.sin(x)[:, None] * m1
            a = m2[2] ** 2 - c2 * (m2 @ m2)
            b = m2[2] * q[:, 2] - c2 * (q @ m2)
            e = q[:, 2] ** 2 - c2 * np.sum(q * q, axis=1)
            return b * b - a * e
        functions += [on_rim, touching]
    kinks = []
    for f in functions:
        values = f(phi)
        change = np.flatnonzero(np.sign(values) != np.sign(np.roll(values, -1)))
        lo, hi = phi[change], phi[change] + 2.0 * math.pi / KINK_SEARCH
        f_lo = values[change]
        for _ in range(KINK_BISECTIONS):
            mid = 0.5 * (lo + hi)
            f_mid = f(mid)
            left = np.sign(f_mid) == np.sign(f_lo)
            lo, f_lo = np.where(left, mid, lo), np.where(left, f_mid, f_lo)
            hi = np.where(left, hi, mid)
        kinks += list(0.5 * (lo + hi))
    return kinks


def weighted_cap_projection(axis, half_angle, weight, bands, split_frame=None, split_cosines=()):
    """(bands**2,) float64: integral over the cap of weight(w) Y_k(w) dw.

    axis : (3,) the cap's centre direction; half_angle in (0, pi].
    weight : callable taking (n, 3) unit directions, returning (n,) float.
    split_frame, split_cosines : the weight may have corners on the cones where u = split_frame @ w
        has u_z / |u| equal to one of split_cosines (a spot's cone edges, in the spot's own frame:
        LightSource.spot_frame); the polar angle is split there so each Gauss piece integrates a
        smooth function.
    """
    frame = frame_about(axis)
    nodes, node_weights = np.polynomial.legendre.leggauss(THETA_NODES)
    kinks = _azimuth_kinks(frame, half_angle, split_frame, split_cosines) if split_frame is not None else []
    phis, phi_weights = azimuth_nodes(kinks)
    dirs, wts = [], []
    for phi, phi_weight in zip(phis, phi_weights):
        around = math.cos(phi) * frame[0] + math.sin(phi) * frame[1]
        cuts = [0.0, half_angle]
        if split_frame is not None:
            cuts += _theta_crossings(frame[2], around, split_frame, split_cosines, half_angle)
        cuts = sorted(cuts)
        for lo, hi in zip(cuts[:-1], cuts[1:]):
            if hi <= lo:
                continue
            theta = 0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes
            dirs.append(np.cos(theta)[:, None] * frame[2] + np.sin(theta)[:, None] * around)
            wts.append(0.5 * (hi - lo) * node_weights * np.sin(theta) * phi_weight)
    dirs, wts = np.concatenate(dirs), np.concatenate(wts)
    values = np.asarray(weight(dirs), dtype=np.float64) * wts
    return sh_basis(dirs, bands).T @ values

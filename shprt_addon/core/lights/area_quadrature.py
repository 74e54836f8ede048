"""Area lights (rectangles and ellipses) over the solid angle they subtend. No bpy use.

Seen from a centre C at height h > 0 in front of the light's plane, a point of the plane at
distance t from the foot F of the perpendicular and azimuth phi (in the light's u, v axes) is
the direction w(psi, phi) = -cos(psi) n + sin(psi) (cos(phi) u + sin(phi) v) with
t = h tan(psi), and the angle between the light's normal n and the ray is psi itself, so the
spread attenuation depends on psi alone. The projection

    integral of att(psi) Y_k(w) sin(psi) dpsi dphi over the part of the plane inside the shape

is taken as Gauss-Legendre in psi on the exact interval that the shape cuts from each
azimuth's ray (the slab method for rectangles, a quadratic for ellipses; both shapes are
convex, so the interval is one piece), and Gauss-Legendre in phi on panels whose ends are
the azimuths where that interval has a corner: the shape's corners, its tangents from F, and
where its outline crosses the spread's circle of radius h tan(spread/2). On each panel the
integrand is smooth, so the rule converges fast; nothing is rendered. It covers lights from
far and tiny to a plane of 1e6 m at 1 m (nearly a hemisphere) alike.
"""

import math

import numpy as np

from ..sh.basis import sh_basis
from .cycles_units import spread_attenuation

#: Gauss nodes in psi per azimuth: the integrand in psi is smooth (sin, cos and tan below the
#: spread's cut-off), 32 nodes integrate it to ~1e-12 for bands <= 5.
PSI_NODES = 32
#: Gauss nodes per azimuth panel, and the widest panel (radians): 8 nodes on panels of at most
#: 2 pi / 48 integrate the smooth interval ends to ~1e-10.
PHI_NODES_PER_PANEL = 8
MAX_PANEL = 2.0 * math.pi / 48
#: Azimuths scanned for the spread circle's crossings of an ellipse's outline (no closed
#: form: a quartic), each refined by bisection to 1e-12 rad.
CROSSING_SCAN = 2048


def _intervals(fu, fv, cos_phi, sin_phi, half_u, half_v, ellipse):
    """(t_in, t_out) (n,) each: where the ray F + t (cos, sin), t >= 0, is inside the shape; t_in >= t_out when empty."""
    if ellipse:
        qa = (cos_phi / half_u) ** 2 + (sin_phi / half_v) ** 2
        qb = 2.0 * (fu * cos_phi / half_u ** 2 + fv * sin_phi / half_v ** 2)
        qc = (fu / half_u) ** 2 + (fv / half_v) ** 2 - 1.0
        disc = qb * qb - 4.0 * qa * qc
        root = np.sqrt(np.clip(disc, 0.0, None))
        # (-b -+ sqrt) / 2a, written to avoid cancellation
        q = -0.5 * (qb + np.copysign(root, qb))
        r1 = np.where(q != 0.0, q / qa, 0.0)
        r2 = np.where(q != 0.0, qc / np.where(q != 0.0, q, 1.0), 0.0)
        lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
        lo = np.where(disc > 0.0, lo, 0.0)
        hi = np.where(disc > 0.0, hi, -1.0)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            lo, hi = np.zeros_like(cos_phi), np.full_like(cos_phi, np.inf)
            for f, half, c in ((fu, half_u, cos_phi), (fv, half_v, sin_phi)):
                a, b = (-half - f) / c, (half - f) / c
                inside = abs(f) <= half
                parallel = np.abs(c) < 1e-300
                lo = np.where(parallel, np.where(inside, lo, 0.0), np.maximum(lo, np.minimum(a, b)))
                hi = np.where(parallel, np.where(inside, hi, -1.0), np.minimum(hi, np.maximum(a, b)))
    return np.maximum(lo, 0.0), hi


def _corner_azimuths(fu, fv, half_u, half_v, ellipse, radius):
    """Azimuths (radians) about F where the azimuth's interval has a corner."""
    out = []
    if ellipse:
        p = np.array([fu / half_u, fv / half_v])
        norm = math.hypot(*p)
        if norm > 1.0:                         # tangents from an outside point: the unit circle's
            base, opening = math.atan2(p[1], p[0]), math.acos(1.0 / norm)
            for theta in (base - opening, base + opening):
                out.append(math.atan2(half_v * math.sin(theta) - fv, half_u * math.cos(theta) - fu))
    else:
        for su in (-1.0, 1.0):
            for sv in (-1.0, 1.0):
                out.append(math.atan2(sv * half_v - fv, su * half_u - fu))
    if math.isfinite(radius):
        phis = 2.0 * math.pi * np.arange(CROSSING_SCAN) / CROSSING_SCAN - math.pi

        def excess(phi):
            t_in, t_out = _intervals(fu, fv, np.cos(phi), np.sin(phi), half_u, half_v, ellipse)
            return np.stack([np.where(t_out > t_in, t_out, 0.0) - radius,
                             np.where(t_out > t_in, t_in, 0.0) - radius])

        values = excess(phis)
        for row in range(2):
            a, b = phis[:-1], phis[1:]
            fa = values[row, :-1]
            changes = np.nonzero(np.sign(fa) != np.sign(values[row, 1:]))[0]
            a, b, fa = a[changes], b[changes], fa[changes]
            for _ in range(40):
                mid = 0.5 * (a + b)
                fm = excess(mid)[row]
                left = np.sign(fm) == np.sign(fa)
                a, fa, b = np.where(left, mid, a), np.where(left, fm, fa), np.where(left, b, mid)
            out.extend((0.5 * (a + b)).tolist())
    return out


def area_light_directions(centre, origin, axis_u, axis_v, normal, len_u, len_v, ellipse, spread):
    """Quadrature of the light's visible region: (directions (n, 3), weights (n,)) or empty arrays.

    The weights include the spread attenuation (1 at spread >= pi) and the solid angle, so
    integral of L(w) f(w) dw = L0 * sum(weights * f(directions)) for the light's radiance
    L0 at its normal. centre, origin : (3,) positions; axis_u, axis_v, normal : (3,) unit
    vectors (normal = the side that emits); len_u, len_v > 0 side lengths; spread in (0, pi].
    """
    offset = np.asarray(centre, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    h = float(offset @ normal)
    empty = (np.zeros((0, 3)), np.zeros(0))
    if not h > 0.0:
        return empty                  # behind the light or in its plane: it emits to the front only
    fu, fv = float(offset @ axis_u), float(offset @ axis_v)
    half_u, half_v = 0.5 * len_u, 0.5 * len_v
    wide = spread >= math.pi
    psi_cap = 0.5 * math.pi if wide else 0.5 * spread
    radius = math.inf if wide else h * math.tan(psi_cap)
    cuts = sorted({(phi + math.pi) % (2.0 * math.pi) - math.pi
                   for phi in _corner_azimuths(fu, fv, half_u, half_v, ellipse, radius)} | {-math.pi, math.pi})
    phi_nodes, phi_w = np.polynomial.legendre.leggauss(PHI_NODES_PER_PANEL)
    phis, phi_weights = [], []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        pieces = max(1, math.ceil((hi - lo) / MAX_PANEL))
        edges = np.linspace(lo, hi, pieces + 1)
        for a, b in zip(edges[:-1], edges[1:]):
            if b > a:
                phis.append(0.5 * (a + b) + 0.5 * (b - a) * phi_nodes)
                phi_weights.append(0.5 * (b - a) * phi_w)
    phis, phi_weights = np.concatenate(phis), np.concatenate(phi_weights)
    cos_phi, sin_phi = np.cos(phis), np.sin(phis)
    t_in, t_out = _intervals(fu, fv, cos_phi, sin_phi, half_u, half_v, ellipse)
    psi_lo = np.minimum(np.arctan2(t_in, h), psi_cap)
    psi_hi = np.minimum(np.arctan2(np.maximum(t_out, 0.0), h), psi_cap)
    psi_hi = np.where(t_out > t_in, np.maximum(psi_hi, psi_lo), psi_lo)
    nodes, node_w = np.polynomial.legendre.leggauss(PSI_NODES)
    half_width = 0.5 * (psi_hi - psi_lo)
    psi = (0.5 * (psi_lo + psi_hi))[:, None] + half_width[:, None] * nodes[None, :]
    weights = (half_width * phi_weights)[:, None] * node_w[None, :] * np.sin(psi)
    keep = weights.ravel() > 0.0
    psi = psi.ravel()[keep]
    around = (np.repeat(cos_phi, PSI_NODES)[keep, None] * axis_u
              + np.repeat(sin_phi, PSI_NODES)[keep, None] * axis_v)
    dirs = -np.cos(psi)[:, None] * normal + np.sin(psi)[:, None] * around
    weights = weights.ravel()[keep]
    if not wide:
        weights = weights * spread_attenuation(np.cos(psi), spread)
    return dirs, weights


def area_light_projection(centre, origin, axis_u, axis_v, normal, len_u, len_v, ellipse, spread, bands):
    """(bands**2,) float64: the area light's SH projection per unit radiance (see above)."""
    dirs, weights = area_light_directions(centre, origin, axis_u, axis_v, normal, len_u, len_v, ellipse, spread)
    if weights.size == 0:
        return np.zeros(bands * bands)
    return sh_basis(dirs, bands).T @ weights


def foot_inside(centre, origin, axis_u, axis_v, normal, len_u, len_v, ellipse):
    """True when the centre is in front of the light and its foot on the plane is inside the shape."""
    offset = np.asarray(centre, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    if not float(offset @ normal) > 0.0:
        return False
    u, v = float(offset @ axis_u) / (0.5 * len_u), float(offset @ axis_v) / (0.5 * len_v)
    return (u * u + v * v <= 1.0) if ellipse else (abs(u) <= 1.0 and abs(v) <= 1.0)

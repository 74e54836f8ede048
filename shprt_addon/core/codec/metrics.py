"""Error figures of a compressed transfer, defined once. No bpy use.

- **Coefficient PSNR of coefficient k**: 10 log10(range_k^2 / MSE_k), range_k the
  coefficient's range over the mesh (Ko & Ko's scale-bias range). For a uniform
  b-bit quantizer of uniformly spread values it is 10 log10(12 (2^b - 1)^2):
  58.9 dB at 8 bits. Values that sit exactly on levels have no error (mid-rise's
  range ends: every unoccluded vertex of a ground plane), so real meshes reach
  59-60 dB, but no 8-bit scale-bias quantizer comes near Ko & Ko's "PSNR > 78 dB"
  for M1 by this measure (docs/NOTES-compression.md: what could give 78 dB).
- **Coefficient PSNR** (one number per mesh): 10 log10(1 / mean_k(MSE_k / range_k^2))
  over the coefficients with a non-zero range: the per-coefficient peak, pooled.
- **Maximum absolute error**: over all vertices and coefficients.
- **Shaded error**, what a user sees: E = sum_k L_k T_k per vertex under the light L
  (luminance of RGB); RMS and maximum of E(decoded) - E(float) as a percentage of the
  brightest vertex's E, and the shaded PSNR 20 log10(max E / RMS error).
- **Energy by coefficient** (Ko & Ko's "Square Norms by Band"): sum over vertices of
  T_k^2 as a share of the sum over all coefficients.
"""

import math

import numpy as np

from ..colour import luminance


def _db(ratio):
    return math.inf if ratio == math.inf else (10.0 * math.log10(ratio) if ratio > 0 else -math.inf)


def coefficient_errors(original, decoded):
    """Per-coefficient range, MSE, PSNR (dB; inf when exact) and max error, and the pooled PSNR."""
    t = np.asarray(original, dtype=np.float64)
    d = np.asarray(decoded, dtype=np.float64)
    ranges = t.max(axis=0) - t.min(axis=0)
    mse = np.mean((d - t) ** 2, axis=0)
    return coefficient_figures(ranges, mse, float(np.max(np.abs(d - t))))


def coefficient_figures(ranges, mse, max_abs_error):
    """coefficient_errors' figures from its statistics: (k,) ranges, (k,) MSE and the largest |error|
    (so a caller that gathers them block by block, core/texels/texel_codes.py, reports the same)."""
    ranges, mse = np.asarray(ranges, dtype=np.float64), np.asarray(mse, dtype=np.float64)
    psnr = [math.inf if m == 0 else _db(r * r / m) if r > 0 else -math.inf for r, m in zip(ranges, mse)]
    spread = ranges > 0
    normalised = float(np.mean(mse[spread] / ranges[spread] ** 2)) if np.any(spread) else 0.0
    return {
        "range": ranges.tolist(),
        "mse": mse.tolist(),
        "psnr_by_coefficient": psnr,
        "coefficient_psnr": math.inf if normalised == 0 else _db(1.0 / normalised),
        "max_abs_error": float(max_abs_error),
    }


def shaded_errors(original, decoded, light):
    """Shaded RMS and max error (% of the brightest vertex) and shaded PSNR under (k, 3) light."""
    t = np.asarray(original, dtype=np.float64)
    weights = shading_luminance(light, t.shape[1])
    e = t @ weights
    e_hat = np.asarray(decoded, dtype=np.float64) @ weights
    error = e_hat - e
    return shaded_figures(float(np.max(np.abs(e))), float(np.sqrt(np.mean(error * error))),
                          float(np.max(np.abs(error))))


def shading_luminance(light, k):
    """(k,) luminance of the light's first k coefficients: E = T @ it is a point's shaded luminance."""
    return luminance(np.asarray(light, dtype=np.float64)[:k])


def shaded_figures(peak, rms, max_error):
    """shaded_errors' figures from its statistics: the brightest |E|, the RMS and the largest |error| of E."""
    return {
        "shaded_rms_percent": 100.0 * rms / peak if peak > 0 else 0.0,
        "shaded_max_percent": 100.0 * max_error / peak if peak > 0 else 0.0,
        "shaded_psnr": math.inf if rms == 0 else _db((peak / rms) ** 2) if peak > 0 else -math.inf,
    }


def energy_by_coefficient(transfer):
    """(k,) share of sum_v T_k^2 in sum_v sum_k T_k^2 (Ko & Ko's 'Square Norms by Band')."""
    t = np.asarray(transfer, dtype=np.float64)
    energy = np.sum(t * t, axis=0)
    total = energy.sum()
    return (energy / total if total > 0 else energy).tolist()


def json_number(value):
    """inf and nan are not JSON: exact results report null (with the 'exact' flag where used)."""
    return None if value is None or not math.isfinite(value) else value


def negative_irradiance_share(transfer, light):
    """Share in [0, 1] of the rows of transfer (n, k) whose irradiance E = T @ L is negative in any channel.

    light : (k', 3) with k' >= k (the light's first k rows are used). A truncated or
    ringing light can make a shadowed point's reconstructed irradiance negative where the
    unoccluded irradiance is not; shaders clamp such channels at 0, and this counts them.
    An empty transfer has share 0.
    """
    t = np.asarray(transfer, dtype=np.float64)
    if t.shape[0] == 0:
        return 0.0
    e = t @ np.asarray(light, dtype=np.float64)[:t.shape[1]]              # (n, 3)
    return float(np.mean(np.any(e < 0.0, axis=1)))

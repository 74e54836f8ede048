"""An automatic preset: the cheapest bands, rays and method that meet a target error. No bpy use.

"Model only what a scene requires." Given a target for the shaded error (RMS of
the irradiance E = sum L_k T_k, as a percentage of the mean), a pilot bake on a
few thousand of the scene's own points measures the three parts of the error and
picks, for each, the cheapest setting that keeps the total within the target:

- **noise** (rays): two pilot bakes at PILOT_RAYS with different seeds differ by
  sqrt(2) times one bake's error; the error falls as rays^-NOISE_EXPONENT
  (measured for the Fibonacci sampler: 0.77, docs/NOTES-bake.md), so the rays
  needed follow;
- **truncation** (bands): E from b bands against E from 5 bands, both with the
  pilot transfer and the light projected to those bands;
- **quantization** (method): each method's shaded RMS on the pilot transfer, in
  bytes-per-vertex order, the first under its share.

The shares: the target is split in quadrature, noise^2 + truncation^2 +
quantization^2 <= target^2, with half the budget (in squares) to noise and a
quarter to each of the others.

An adaptive stop per vertex is measured too (``adaptive_saving``): after
ADAPTIVE_FIRST_RAYS, a vertex that sees all of its hemisphere or none of it is
done (the estimator is exact there); only the others get the full count.
"""

import math

import numpy as np

from ..bands import MAX_BANDS
from ..codec.compression import CompressionSettings
from ..colour import luminance
from .transfer import TransferSettings, bake_transfer

PILOT_POINTS = 3000
PILOT_RAYS = 64
NOISE_EXPONENT = 0.77
RAY_LADDER = [16, 32, 64, 128, 256, 512, 1024, 2048, 4096]
#: Cheapest first (bytes per vertex), float last.
METHOD_LADDER = [("M4", 32), ("auto", 32), ("M3", 48), ("auto", 48), ("M1", 72), ("auto", 64), ("float", None)]
ADAPTIVE_FIRST_RAYS = 32


def _shaded_rms_percent(transfer, reference, light):
    e = luminance(transfer @ light[:transfer.shape[1]])
    r = luminance(reference @ light[:reference.shape[1]])
    return 100.0 * float(np.sqrt(np.mean((e - r) ** 2))) / max(float(np.mean(np.abs(r))), 1e-30)


def choose_preset(points, normals, occluder, lights, target_percent, seed=0, bands=None, trace_options=None,
                  max_bands=MAX_BANDS, quantizer="midrise", should_cancel=None):
    """Pick (bands, rays, method) for a target shaded RMS error in percent.

    lights : dict bands -> (bands**2, 3) light coefficients for bands 1..B (B = 5: every choice).
    bands : optional, the band count to use (then only rays and method are chosen).
    max_bands : the most bands the choice may take (the output cannot carry more: a texel bake
        exported to glTF has 3); a target its truncation misses there is out of reach.
    quantizer : the uniform quantizer the bake's M1-M4 will use (core/codec/quantizers.py), measured so.
    should_cancel : optional callable; the pilot's bakes raise BakeCancelled once it returns True.
    trace_options : optional dict of the tracer's per-point geometry, each (p, ...) like
        points (spacing, inward, face_normals: core/sampling/surface_points.py
        point_trace_options), so that the pilot lifts and nudges its rays as the bake will.
    Returns a dict with the choice and the pilot's measurements.
    """
    forced_bands = bands
    rng = np.random.default_rng(seed)
    picks = rng.choice(len(points), min(PILOT_POINTS, len(points)), replace=False)
    p, n = np.asarray(points)[picks], np.asarray(normals)[picks]
    options = {name: np.asarray(values)[picks] for name, values in (trace_options or {}).items()}
    pilot_a = bake_transfer(p, n, occluder, TransferSettings(bands=5, rays=PILOT_RAYS, seed=seed + 1),
                            should_cancel=should_cancel, **options)
    pilot_b = bake_transfer(p, n, occluder, TransferSettings(bands=5, rays=PILOT_RAYS, seed=seed + 2),
                            should_cancel=should_cancel, **options)
    mean = 0.5 * (pilot_a + pilot_b)
    noise_budget = target_percent / math.sqrt(2.0)
    other_budget = target_percent / 2.0
    # Bands: the fewest whose truncation is under its share. A light of fewer than 5 bands (the panel's
    # stored light as projected) shades the transfer's higher bands with zeros: its own bands are the full
    # shading, and the choice takes no more.
    top = max(lights)
    max_bands = min(max_bands, top)
    full = luminance(mean[:, :top * top] @ lights[top])
    truncation = {}
    for b in range(1, top + 1):
        e = luminance(mean[:, :b * b] @ lights[b])
        truncation[b] = 100.0 * float(np.sqrt(np.mean((e - full) ** 2))) / max(float(np.mean(np.abs(full))), 1e-30)
    bands = forced_bands or next((b for b in range(1, max_bands + 1) if truncation[b] <= other_budget), max_bands)
    light = lights[bands]
    # Rays: one pilot bake's noise at PILOT_RAYS, then the power law.
    noise_at_pilot = _shaded_rms_percent(pilot_a[:, :bands * bands], pilot_b[:, :bands * bands], light) / math.sqrt(2)
    rays = next((r for r in RAY_LADDER if noise_at_pilot * (PILOT_RAYS / r) ** NOISE_EXPONENT <= noise_budget),
                RAY_LADDER[-1])
    # Method: the cheapest whose quantization is under its share (bands <= 3 only).
    quantization = {}
    method = ("float", None)
    for name, budget in METHOD_LADDER:
        if name == "float" or bands > 3:
            method = ("float", None)
            break
        # As the bake packs it: an automatic allocation for the shaded error under this light
        # (blender/bake/target_error.py gives the bake objective 'shading' and lights[bands]).
        settings = CompressionSettings(name, quantizer, budget if name == "auto" else 48, "shading")
        t = mean[:, :bands * bands]
        codec = settings.design(t, light)
        error = _shaded_rms_percent(codec.decode(codec.encode(t)), t, light)
        quantization[codec.method] = error
        if error <= other_budget:
            method = (name, budget)
            break
    predicted = noise_at_pilot * (PILOT_RAYS / rays) ** NOISE_EXPONENT
    # What the ladders' ends could not bring under its share: the most rays, the most bands.
    short = ([f"noise {predicted:.3g}% at {rays} rays"] if predicted > noise_budget else []) + \
        ([f"truncation {truncation[bands]:.3g}% at {bands} bands"] if truncation[bands] > other_budget else [])
    return {"bands": bands, "rays": rays, "method": method[0], "budget": method[1],
            "truncation_percent": truncation, "noise_percent_at_pilot": noise_at_pilot,
            "predicted_noise_percent": predicted, "out_of_reach": short,
            "quantization_percent": quantization, "pilot_points": len(p)}


def choose_object_presets(objects, occluder, lights, target_percent, seed=0, max_bands=MAX_BANDS,
                          quantizer="midrise", should_cancel=None):
    """Per-object presets for one group: what each object needs, not what the hardest one needs.

    objects : list of (name, points (p, 3), normals (p, 3)) or (name, points, normals,
        trace_options), each object's traced points (trace_options: as choose_preset's).
    A group shares one band count (one light, projected to those bands, lights every
    object and goes into the report and the glTF): the most any object needs. Each
    object then gets the fewest rays and the cheapest method that meet the target on
    its own pilot (a ground plane's open points have no noise and quantize well).
    max_bands, quantizer, should_cancel : as choose_preset's.
    Returns {"bands": B, "objects": {name: choose_preset's dict, bands B}}.
    """
    objects = [tuple(entry) + (None,) * (4 - len(entry)) for entry in objects]
    first = {name: choose_preset(p, n, occluder, lights, target_percent, seed, trace_options=options,
                                 max_bands=max_bands, quantizer=quantizer, should_cancel=should_cancel)
             for name, p, n, options in objects if len(p)}
    bands = max((preset["bands"] for preset in first.values()), default=1)
    chosen = {}
    for name, p, n, options in objects:
        if not len(p):
            continue
        preset = first[name]
        chosen[name] = preset if preset["bands"] == bands else choose_preset(
            p, n, occluder, lights, target_percent, seed, bands=bands, trace_options=options, quantizer=quantizer,
            should_cancel=should_cancel)
    return {"bands": bands, "objects": chosen}


def bake_transfer_adaptive(points, normals, occluder, settings, first_rays=ADAPTIVE_FIRST_RAYS, **kwargs):
    """Like bake_transfer, but vertices that see all or none of their hemisphere after
    ``first_rays`` rays stop there (their transfer is then exact). Returns (transfer, rays traced)."""
    first = TransferSettings(bands=settings.bands, rays=first_rays, sampler=settings.sampler, seed=settings.seed,
                             offset_fraction=settings.offset_fraction, offset_ulps=settings.offset_ulps)
    quick = bake_transfer(points, normals, occluder, first, **kwargs)
    from ..sh.convolution import clamped_cosine_coefficients
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    open_sky = np.all(np.abs(quick - clamped_cosine_coefficients(n, settings.bands)) < 1e-9, axis=1)
    closed = np.all(quick == 0.0, axis=1)
    rest = ~(open_sky | closed)
    out = quick.copy()
    if np.any(rest):
        if kwargs.get("spacing") is not None:         # per point: the rest's own
            kwargs = dict(kwargs, spacing=np.asarray(kwargs["spacing"])[rest])
        out[rest] = bake_transfer(np.asarray(points)[rest], n[rest], occluder, settings, **kwargs)
    traced = len(points) * first_rays + int(rest.sum()) * settings.rays
    return out, traced

"""A bake to a target error (``bake --target-error``, the panel's Target Error): a pilot per object
picks rays and method, and one band count for the group (core/bake/auto_preset.py), then the job
bakes with them; each object's result says what it got and why.

Used by the command line (cli: it prints a line per object) and by the panel's bake operator
(TargetErrorBake, which runs the pilot in the operator's worker thread before the bake).
"""

from ...core.bands import MAX_BANDS


def lights_by_bands(light):
    """{bands: (bands**2, 3) rows of ``light``} for every band count ``light`` holds (at least 1)."""
    most = min(MAX_BANDS, int(round(len(light) ** 0.5)))
    return {b: light[:b * b] for b in range(1, most + 1)}


def choose_presets(job, target_percent, light, seed, sampler, max_bands=MAX_BANDS, should_cancel=None):
    """Run the pilot on ``job``'s targets and give the job what it chose; returns core's choice
    ({"bands": B, "objects": {name: preset}}).

    light : (k, 3) light, not black, with as many bands as the choice may take (25 rows for all 5);
        the choice takes no more bands than it holds, nor than ``max_bands``.
    should_cancel : optional callable (the panel's Esc): the pilot raises BakeCancelled once it says True.
    With bounces the gather traces the whole ray scene at one ray count, so every object gets the
    most demanding object's rays (its bands and method stay its own). The group's own settings
    (for anything not in the presets) follow the most demanding object.
    """
    from ...core.bake.auto_preset import choose_object_presets
    from ...core.bake.transfer import TransferSettings
    from ...core.codec.compression import CompressionSettings
    from ...core.sampling.surface_points import point_trace_options
    lights = lights_by_bands(light)
    # The pilot traces as the bake will: the same lift, nudge and horizon per point.
    groups = [(t.name, t.samples.positions, t.samples.normals, point_trace_options(t.samples)) for t in job.targets]
    # The pilot chooses the direct codes' methods; the quantizer of M1-M4 and the RGB codec stay as given.
    quantizer, rgb_codec = job.compression.quantizer, job.compression.rgb_codec
    chosen = choose_object_presets(groups, job.occluder, lights, target_percent, seed=seed,
                                   max_bands=min(max_bands, max(lights)), quantizer=quantizer,
                                   should_cancel=should_cancel)
    bands = chosen["bands"]
    if job.bounce_settings.bounces > 0:
        most = max((p["rays"] for p in chosen["objects"].values()), default=job.settings.rays)
        for preset in chosen["objects"].values():
            preset["rays"] = most

    def settings_of(preset):
        return (TransferSettings(bands=bands, rays=preset["rays"], sampler=sampler, seed=seed),
                CompressionSettings(preset["method"], quantizer, preset["budget"] or 48, "shading", rgb_codec))
    for name, preset in chosen["objects"].items():
        job.target_settings[name] = settings_of(preset)
    job.settings, job.compression = settings_of(_most_demanding(chosen, job))
    job.light = lights[bands]
    from ..scene.bake_inputs import BakeInputError
    try:
        job.check_settings()          # more bands than given: a texel bake's maps may no longer fit in memory
    except BakeInputError as error:
        raise BakeInputError(f"the target error {target_percent:g}% needs {bands} bands, and at those {error}, "
                             f"or a larger target error") from None
    return chosen


def _most_demanding(chosen, job):
    """The preset with the most rays, which the group's own settings follow (for anything not in the
    presets); with no object chosen, the job's rays in float."""
    presets = chosen["objects"].values()
    return max(presets, key=lambda p: p["rays"]) if presets else {"rays": job.settings.rays, "method": "float",
                                                                   "budget": None}


def group_preset(chosen, job):
    """The group's (rays, method as the report names it) after choose_presets: 'per-object' when the
    objects got different methods."""
    methods = {(p["method"], p["budget"]) for p in chosen["objects"].values()}
    top = _most_demanding(chosen, job)
    return top["rays"], ("per-object" if len(methods) > 1 else preset_method(top))


def record_presets(result, chosen, target_percent, setting="--target-error"):
    """Each result object's ``preset`` (what it got and why), and a note per object out of reach,
    naming the ``setting`` as the user gave it (the flag, or the panel's Target Error)."""
    for name, own in chosen["objects"].items():
        if own["out_of_reach"]:
            # The ladders end (4096 rays, 5 bands): the bake is the closest they come, and says so.
            result.notes.append(f"{setting} {target_percent}%: object '{name}' is out of reach: at the most "
                                f"the presets give, the pilot predicts {' and '.join(own['out_of_reach'])}")
    for entry in result.objects:
        own = chosen["objects"].get(entry.name)
        if own is not None:
            entry.preset = preset_report(own)


def preset_method(preset):
    """A preset's method as the report names it: M1 .. M4, float, or auto with its budget (auto48)."""
    return preset["method"] if preset["method"] != "auto" else f"auto{preset['budget']}"


def preset_line(name, bands, preset):
    """One object's choice in words: "'Box': 3 bands, 64 rays, method M4 (32 bits)"."""
    bits = f" ({preset['budget']} bits)" if preset["budget"] else ""
    return f"'{name}': {bands} bands, {preset['rays']} rays, method {preset_method(preset)}{bits}"


def preset_report(preset):
    """The report's per-object ``preset``: the choice and the pilot's measurements (JSON-safe)."""
    return {"bands": preset["bands"], "rays": preset["rays"], "method": preset_method(preset),
            "noise_percent_at_pilot": preset["noise_percent_at_pilot"],
            "predicted_noise_percent": preset["predicted_noise_percent"],
            "truncation_percent": {str(b): v for b, v in preset["truncation_percent"].items()},
            "quantization_percent": preset["quantization_percent"], "pilot_points": preset["pilot_points"],
            "reached": not preset["out_of_reach"]}


#: How the panel's messages name its setting (scene.shprt.target_error).
SETTING = "Target Error"


class TargetErrorBake:
    """A bake job (BakeJob or TexelBakeJob) that runs the pilot first, in run() (the panel's worker
    thread), then the job; finish() records each object's preset, and gives the result
    ``chosen_lines``: what each object got, in words. Otherwise it is the job."""

    def __init__(self, job, target_percent, light, seed, sampler, max_bands=MAX_BANDS):
        self.job, self.target_percent, self.light = job, target_percent, light
        self.seed, self.sampler, self.max_bands = seed, sampler, max_bands
        self.chosen = None

    def __getattr__(self, name):             # targets, notes, total_points, ...: the job's
        return getattr(self.job, name)

    def run(self, progress=None, should_cancel=None):
        self.chosen = choose_presets(self.job, self.target_percent, self.light, self.seed, self.sampler,
                                     self.max_bands, should_cancel=should_cancel)     # (Esc stops the pilot too)
        return self.job.run(progress=progress, should_cancel=should_cancel)

    def finish(self):
        result = self.job.finish()
        record_presets(result, self.chosen, self.target_percent, SETTING)
        bands = self.chosen["bands"]
        result.chosen_lines = [f"{SETTING} {self.target_percent:g}%: {preset_line(name, bands, preset)}"
                               for name, preset in self.chosen["objects"].items()]
        return result

    def discard(self):
        self.job.discard()

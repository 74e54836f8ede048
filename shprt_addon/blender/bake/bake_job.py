"""A bake from start to finish: read the objects, build one occluder scene, trace, write.

Used by the shprt.bake operator and by ``python -m shprt_addon bake``. Objects baked
together go into one acceleration structure, so they shadow each other (Ko & Ko:
"group objects together in acceleration structure"); by default every other visible
object that renders casts shadows too, or only the group, and an occluder collection
adds objects (scene/bake_inputs.py). The scene goes down once (read_bake_inputs:
arrays), through the core (trace, compress) and up once (write_bakes: attributes).
"""

import datetime
import time
from contextlib import contextmanager

import numpy as np

from ... import __version__
from ...core.codec.compression import CompressionSettings
from ...core.codec.rgb_codecs import design_rgb_codec, rgb_shaded_errors
from ...core.codec.metrics import (coefficient_errors, energy_by_coefficient, json_number,
                                   negative_irradiance_share, shaded_errors)
from ...core.bake.trace_points import scatter_to_elements
from ...core.bake.denoise import denoise_mesh_transfer
from ...core.sampling.surface_points import has_area
from ...core.bake.fit_bake import bake_mesh_transfer
from ...core.bake.staleness import geometry_hash, group_hash, light_hash
from ...core.bake.bounces import BounceSettings, bake_with_bounces
from ...core.bake.transfer import AO_NORMALISER, bake_transfer
from ...core.bake.huge_pages import without_huge_pages_during
from ...core.sh.convolution import (AUTO_WINDOW, AUTO_WINDOW_SHAPE, WINDOWS, apply_window, widest_nonnegative_width,
                                    window_factors)
from ...raytrace.embree_occluder import EmbreeOccluder, embree_available
from ...raytrace.timed_occluder import TimedOccluder
from ...raytrace.traversal import DEFAULT_TRAVERSAL, check_traversal
from ...raytrace.triangle_scene import TriangleScene, merge_triangle_sets
from ..scene.attributes import write_bakes
from ..scene.materials import drop_replaced_previews, release_preview_slots
from ..scene.texel_images import previous_texel_images, remove_unnamed_images
from ..scene.bounce_inputs import gather_inputs, kept_rows, part_reader
from ..scene.bake_inputs import BakeInputError, commit_targets, discard_targets, drop_zero_area, read_bake_inputs
from ..scene.staleness import bake_fingerprints, scene_light
from .stage_clock import StageClock
from ..scene.light_store import light_rows

SLOW_BACKEND_WARNING = ("embreex is not available in this Python: baking with Blender's BVHTree, "
                        "which is tens of times slower; install the extension build that bundles embreex")


#: Mean AO below which a baked object gets a note that its normals may point inwards: a closed mesh
#: wound inwards bakes near 0 everywhere (the PLY Stanford bunny: 0.016), an open object in a scene
#: rarely falls below a few percent on average (a floor under a box: 0.8).
DARK_MEAN_AO = 0.05


class ObjectResult:
    """What a bake did to one object (the report's ``objects`` entries)."""

    def __init__(self, name, vertices, points, domain, seconds, degenerate):
        self.name, self.vertices, self.points = name, vertices, points
        self.domain, self.seconds, self.degenerate = domain, seconds, degenerate
        self.bytes_per_vertex, self.errors, self.energy = None, None, None
        self.negative_irradiance_share = None         # needs a light
        self.surface_error = None        # core/bake/surface_error.py's entry, when asked for
        self.fit = None                  # core/bake/fit_bake.py's details of how the values were found
        self.preset = None               # what --target-error chose for this object, and why
        self.energy_per_bounce = None    # with bounces: mean T_0 per channel, direct then each bounce
        self.rgb_codes = None            # with bounces and a packed method: the RGB codes' report entries

    def as_report(self):
        report = {"name": self.name, "vertices": self.vertices, "sample_points": self.points,
                  "domain": self.domain, "seconds": self.seconds, "degenerate_elements": self.degenerate,
                  "energy_by_coefficient": self.energy,
                  "negative_irradiance_share": self.negative_irradiance_share}
        if self.energy_per_bounce is not None:
            report["energy_per_bounce"] = self.energy_per_bounce
            total = np.sum(self.energy_per_bounce, axis=0)
            report["bounce_share"] = [[json_number(x) for x in (np.asarray(e) / np.where(total > 0, total, 1.0))]
                                      for e in self.energy_per_bounce]
        if self.bytes_per_vertex is not None:
            report["bytes_per_vertex"] = self.bytes_per_vertex
            report.update({k: ([json_number(x) for x in v] if isinstance(v, list) else json_number(v))
                           for k, v in self.errors.items()})
        if self.rgb_codes is not None:
            report.update(self.rgb_codes)
        if self.preset is not None:
            report["preset"] = self.preset
        if self.fit is not None:
            report.update(self.fit)      # "fit": its name, and a least-squares fit's samples, rays, pull, iterations
        if self.surface_error is not None:
            report["surface_error"] = self.surface_error
        return report


def compression_figures(per_element, codec, light):
    """Packed codes, the decoded transfer and the error figures of one mesh (core/codec/metrics.py)."""
    packed = codec.encode(per_element)
    decoded = codec.decode(packed)
    errors = coefficient_errors(per_element, decoded)
    errors.update(shaded_errors(per_element, decoded, light) if light is not None else
                  {"shaded_rms_percent": None, "shaded_max_percent": None, "shaded_psnr": None})
    errors["exact"] = bool(errors["max_abs_error"] == 0.0)
    return packed, decoded, errors


class BakeResult:
    """What a bake did: ``objects`` (ObjectResult list), ``rays``, ``seconds``, ``backend``, ``notes``,
    ``occluders`` (what cast shadows: the report's ``occluders`` dict).
    ``stages``: {stage: seconds} for every name of stage_clock.STAGES (the report's ``stages``)."""

    def __init__(self, objects, rays, seconds, backend, notes, occluders=None, stages=None):
        self.stages = stages
        self.objects, self.rays, self.seconds = objects, rays, seconds
        self.backend, self.notes, self.occluders = backend, notes, occluders
        self.bounces = self.bounces_done = 0
        self.bounces_stopped_early = False


def gather_progress(progress, total_points, bounces):
    """bake_with_bounces' progress(stage, done, total) as run()'s progress(points done, total points),
    or None: the direct pass (with its back faces) and each bounce are equal shares of the total."""
    if progress is None:
        return None
    passes = 1 + bounces
    shown = [0]

    def report(stage, done, total):
        share = done / total if total else 1.0
        if stage.startswith("bounce "):             # pass N of 0 .. bounces
            fraction = (int(stage.split()[1]) + share) / passes
        elif stage == "direct":
            fraction = share / passes
        else:                   # back faces: found as the direct pass ends, their count unknown before
            fraction = 1 / passes
        # Never backwards: a pass's first block may report less than the rounding of the last.
        shown[0] = max(shown[0], min(total_points, int(round(fraction * total_points))))
        progress(shown[0], total_points)
    return report


def make_occluder(triangle_scene, backend="auto", traversal=DEFAULT_TRAVERSAL):
    """The fastest available back end (or the one named); returns (occluder, notes).

    backend 'none': no ray structure at all (a bake traced elsewhere: --export-job,
    --cluster, apply-job), only the scene's frame.
    traversal : a name of raytrace/traversal.py's TRAVERSALS, for Embree; Blender's BVHTree
    has no such choice (a note says so when 'fast' was asked).
    """
    check_traversal(traversal)
    if backend == "none":
        from ...raytrace.untraced import UntracedScene
        return UntracedScene(triangle_scene), []
    if backend in ("auto", "embree") and embree_available():
        return EmbreeOccluder(triangle_scene, traversal=traversal), []
    if backend == "embree":
        raise BakeInputError("the embree back end was asked for, but embreex cannot be imported")
    from ...raytrace.bvhtree_occluder import BVHTreeOccluder
    notes = [SLOW_BACKEND_WARNING]
    if traversal != DEFAULT_TRAVERSAL:
        notes.append(f"traversal '{traversal}' is Embree's: Blender's BVHTree traced this bake with its own test")
    return BVHTreeOccluder(triangle_scene), notes


class BakeJob:
    """One bake in three phases, so that a modal operator can trace in a worker thread.

    ``prepare`` (main thread: reads Blender data, builds the occluder), ``run``
    (any thread: numpy and Embree only, no bpy; checks ``should_cancel`` between
    blocks), ``finish`` (main thread: writes every mesh at once, or none). ``discard``
    undoes ``prepare``'s repairs when the bake does not finish.

    ``stages`` ({stage: seconds}, stage_clock.STAGES) grows as the phases run.
    """

    # Each phase runs without transparent huge pages (core/bake/huge_pages.py: the first bake in
    # a process spent most of its reading and building in the kernel); the phases may run in two threads.
    @without_huge_pages_during
    def __init__(self, objects, depsgraph, settings, occluder_collection=None, make_single_user=False,
                 apply_modifiers=False, backend="auto", workers=None, compression=None, light=None,
                 occluder_scope="scene", window=None, stage=None, surface_error=None, fit=None, denoise=False,
                 bounces=None, albedo=None, traversal=DEFAULT_TRAVERSAL):
        """bounces : core BounceSettings (default none: the shadowed direct transfer only);
        albedo : optional (3,) RGB for every surface instead of the materials' (--albedo);
        traversal : how Embree tests triangles, a name of raytrace/traversal.py's TRAVERSALS."""
        try:                                 # checked before the scene is read
            self.traversal = check_traversal(traversal)
        except ValueError as error:
            raise BakeInputError(str(error)) from None
        self.clock = StageClock()
        self.stages = self.clock.seconds
        self.settings, self.workers = settings, workers
        self.bounce_settings = bounces or BounceSettings()
        self.albedo_override = albedo
        self.fit = fit                       # core.bake.fit_bake.FitSettings or None (point)
        self.denoise = denoise               # core/bake/denoise.py's neighbour filter, or not
        # name -> (TransferSettings, CompressionSettings) for objects that differ from the group's
        # (--target-error's per-object preset); the group's light and bands are the same for all.
        self.target_settings = {}
        self.surface_error = surface_error   # SurfaceErrorSettings or None (off)
        self.compression = compression or CompressionSettings()
        self.light = light
        #: None: ``light`` is used as given. Else a name of core.sh.convolution.WINDOWS or
        #: 'auto': ``light`` is the unwindowed light, windowed once the transfer is traced
        #: (auto: the widest Hanning width that shades every baked point non-negatively).
        self.window, self.window_width = window, None
        self.window_shape = "none"            # the window's shape as applied (auto: Hanning or none)
        self.unwindowed_light = light
        if window is not None and window != AUTO_WINDOW and window not in WINDOWS:
            raise BakeInputError(f"window must be one of {', '.join(WINDOWS + (AUTO_WINDOW,))}, got {window!r}")
        self.stage = stage or (lambda text: None)
        try:
            self.compression.check_bands(settings.bands)
        except ValueError as error:
            raise BakeInputError(str(error)) from None
        self.start = time.perf_counter()
        self.stage(f"reading the meshes of {len(objects)} object(s)")
        # Repairs (single-user copies, applied modifiers) make new meshes that the objects
        # get only once every attribute is written; any failure before deletes them.
        self.part_notes = []
        # With bounces every part's points and albedo are read as its mesh goes by.
        on_part = part_reader(self.part_notes, albedo) if self.bounce_settings.bounces > 0 else None
        with self.clock.stage("reading"):
            inputs = read_bake_inputs(objects, depsgraph, occluder_scope, occluder_collection, make_single_user,
                                      apply_modifiers, on_part=on_part)
        self.targets, self.notes = inputs.targets, inputs.notes
        self.notes += self.part_notes
        self.stage("building the ray scene")
        try:
            with self.clock.stage("building"):
                self.occluder = self._build_occluder(inputs, backend)
            with self.clock.stage("hashing"):
                # A bake whose bounces read the materials' colours keeps their fingerprint too.
                self.fingerprints = bake_fingerprints([t.object for t in self.targets], depsgraph, occluder_scope,
                                                      occluder_collection,
                                                      albedo=self.bounce_settings.bounces > 0 and albedo is None)
                self._occluder_parts = inputs.occluder_parts         # for record_light
                self.group_hash = group_hash(inputs.occluder_parts,
                                             [(t.samples.positions, t.samples.normals) for t in self.targets],
                                             scene_light(depsgraph.scene))
        except BaseException:
            discard_targets(self.targets)
            raise
        self.occluders = inputs.census.as_report()
        self.vertex_counts = [len(t.mesh.vertices) for t in self.targets]
        self.total_points = sum(t.samples.positions.shape[0] for t in self.targets)
        self.writes, self.packed, self.decoded, self.results = [], [], [], []
        self.dark_objects = []               # (name, mean AO) of objects dark everywhere (_note_if_dark_everywhere)
        self.rgb_packed, self.rgb_decoded = [], []        # one per write: RGB codes and their decoding, or None
        self.rgb, self.bounce_energy, self.bounce_result, self.gather = [], {}, None, None
        if self.bounce_settings.bounces > 0:
            self.gather = gather_inputs(inputs.part_extras, self.keep)

    def _build_occluder(self, inputs, backend):
        vertices, triangles = merge_triangle_sets(inputs.occluder_parts)
        # The targets' parts come first; their degenerate masks are already measured.
        kept, dropped = drop_zero_area(vertices, triangles, [t.arrays.degenerate for t in self.targets])
        if dropped:
            self.notes.append(f"{dropped} zero-area triangle(s) ignored as occluders")
            if kept.shape[0] == 0:
                names = sorted(set(inputs.census.objects) | {t.name for t in self.targets})
                raise BakeInputError("every triangle of the bake has zero area (objects "
                                     + ", ".join(f"'{n}'" for n in names[:8]) + (", ..." if len(names) > 8 else "")
                                     + "): nothing can cast a shadow")
        scene = TriangleScene(vertices, kept)
        inputs.census.triangles = int(kept.shape[0])
        self.keep = kept_rows(triangles, kept)
        #: World-space (vertices (v, 3) float64, triangles (t, 3) int32) of the ray scene,
        #: what a job file carries to workers (blender/bake/job_export.py).
        self.occluder_geometry = (vertices, scene.triangles)
        occluder, backend_notes = make_occluder(scene, backend, self.traversal)
        self.notes += backend_notes
        return TimedOccluder(occluder)          # its time inside the back end splits tracing from projecting

    @property
    def rays(self):
        traced = getattr(self, "traced_rays", None)      # set by run(): a least-squares fit's own plan
        return self.total_points * self.settings.rays if traced is None else traced

    def _bake_bounces(self, should_cancel, front_direct=None, progress=None):
        """Direct transfer and bounces of every target in one gather over the whole ray scene
        (front_direct: its first pass traced elsewhere, core bake_with_bounces).

        progress : optional callable(points done, total points) as run() takes it: the gather's
        passes (the direct light with its back faces, then each bounce) are equal shares of the
        total, each moving as its blocks finish."""
        points, albedo = self.gather
        self.stage(f"gathering {self.bounce_settings.bounces} diffuse bounce(s) over "
                   f"{points.positions.shape[0]:,} points of the ray scene")
        self.bounce_result = bake_with_bounces(points, self.total_points, self.occluder, self.settings,
                                               self.bounce_settings, albedo, workers=self.workers,
                                               should_cancel=should_cancel, front_direct=front_direct,
                                               progress=gather_progress(progress, self.total_points,
                                                                        self.bounce_settings.bounces))
        return self.bounce_result

    @without_huge_pages_during
    def run(self, progress=None, should_cancel=None):
        """Trace and compress every target (no bpy here: safe in a worker thread)."""
        traced = self._trace(progress, should_cancel)
        with self.clock.stage("quantizing"):
            self._choose_window([per_element for per_element, _, _ in traced])
        for target, vertices, (per_element, seconds, details) in zip(self.targets, self.vertex_counts, traced):
            self._compress(target, vertices, per_element, seconds, details, should_cancel)

    @without_huge_pages_during
    def run_traced(self, per_point, backend, back_hit=None):
        """Compress transfer traced elsewhere (a job's rows: farm/, apply-job, --cluster) as run() does.

        per_point : (total_points, bands**2) float64, every target's points in order, as
        bake_transfer traced them for the point fit (the only fit a job carries). With
        bounces: (gather points, bands**2), the gather's first pass over every point of the
        ray scene (core trace_gather_direct), and ``back_hit`` the sorted ids of the triangles
        its rays hit from behind; the rest of the gather runs here, on this job's ray scene.
        backend : the name of what traced them (the metadata's and the report's back end).
        """
        if self.fit is not None and self.fit.fit != "point":
            raise ValueError(f"a job carries the point fit only, not {self.fit.fit}")
        if self.bounce_settings.bounces > 0:
            self._run_traced_bounces(per_point, backend, back_hit)
            return
        if per_point.shape != (self.total_points, self.settings.bands ** 2):
            raise ValueError(f"traced rows of shape {per_point.shape} for {self.total_points} points")
        traced, first = [], 0
        self.traced_rays = 0
        for target in self.targets:
            samples = target.samples
            count = samples.positions.shape[0]
            rows = per_point[first:first + count]
            settings, _ = self._settings_of(target)
            self.traced_rays += count * settings.rays
            if self.denoise:
                rows = denoise_mesh_transfer(rows, target.arrays, samples, settings.rays)
            traced.append((scatter_to_elements(rows, samples.element_to_point), 0.0, {"fit": "point"}))
            first += count
        self.occluder.name = backend
        self._choose_window([per_element for per_element, _, _ in traced])
        for target, vertices, (per_element, seconds, details) in zip(self.targets, self.vertex_counts, traced):
            self._compress(target, vertices, per_element, seconds, details)

    def _run_traced_bounces(self, per_point, backend, back_hit):
        """run_traced of a job with bounces: the gather from the traced first pass, then as run()."""
        points, _ = self.gather
        width = self.settings.bands ** 2
        if back_hit is None or per_point.shape != (points.positions.shape[0], width):
            raise ValueError(f"traced rows of shape {per_point.shape} (back-face hits: {back_hit is not None}) "
                             f"for the {points.positions.shape[0]} gather points of a bake with bounces")
        self.traced_rays = 0
        bounced = self._bake_bounces(None, front_direct=(per_point, back_hit))
        traced = self._bounced_targets(bounced, None)
        self.traced_rays += bounced.rays
        self.occluder.name = backend
        self._choose_window([per_element for per_element, _, _ in traced])
        for target, vertices, (per_element, seconds, details) in zip(self.targets, self.vertex_counts, traced):
            self._compress(target, vertices, per_element, seconds, details)

    def _bounced_targets(self, bounced, should_cancel):
        """[(per_element direct, seconds, fit details)] per target from a BounceResult (_fit_bounced)."""
        traced, first_index = [], 0
        for target in self.targets:
            start = time.perf_counter()
            settings, _ = self._settings_of(target)
            traced.append(self._fit_bounced(target, bounced, first_index, settings, should_cancel, start))
            first_index += target.samples.positions.shape[0]
        return traced

    def _trace(self, progress, should_cancel):
        """[(per_element (e, bands**2) transfer, seconds, the fit's details)] per target.

        Tracing and projecting run interleaved in bake_transfer's worker threads, so each
        target's trace is split by the share of those threads' time spent inside the back
        end (raytrace/timed_occluder.py): that share is tracing, the rest (ray set-up, SH
        projection, the rotation to world space, a fit's solve, --denoise) projecting.
        """
        done_before = [0]

        def target_progress(done, _count):
            if progress is not None:
                progress(done_before[0] + done, self.total_points)

        self.stage(f"tracing {self.rays:,} rays ({self.total_points:,} points x {self.settings.rays})")
        traced, first_index = [], 0
        self.traced_rays = 0
        if self.bounce_settings.bounces > 0:
            bounced = self._bake_bounces(should_cancel, progress=progress)
            traced = self._bounced_targets(bounced, should_cancel)
            self.traced_rays += bounced.rays
            return traced
        for target in self.targets:
            start = time.perf_counter()
            samples = target.samples
            settings, _ = self._settings_of(target)
            with self._traced():                       # this target's threads only
                fitted = bake_mesh_transfer(target.arrays, samples, self.occluder, settings, self.fit,
                                            first_index=first_index, progress=target_progress,
                                            should_cancel=should_cancel, workers=self.workers, trace=bake_transfer)
                per_point = fitted.per_point
                self.traced_rays += fitted.rays
                if self.denoise:
                    per_point = denoise_mesh_transfer(per_point, target.arrays, samples, settings.rays)
            traced.append((scatter_to_elements(per_point, samples.element_to_point), time.perf_counter() - start,
                           fitted.details))
            first_index += samples.positions.shape[0]
            done_before[0] += samples.positions.shape[0]
        return traced

    @contextmanager
    def _traced(self):
        """Time the block as tracing and projecting: its wall time split by the share of the worker
        threads' time spent inside the ray back end (raytrace/timed_occluder.py)."""
        start, inside_before = time.perf_counter(), self.occluder.seconds
        self.occluder.threads = set()
        try:
            yield
        finally:
            wall = time.perf_counter() - start
            tracing = min(wall, (self.occluder.seconds - inside_before) / max(1, len(self.occluder.threads)))
            self.clock.add("tracing", tracing)
            self.clock.add("projecting", wall - tracing)

    def _fit_bounced(self, target, bounced, first_index, settings, should_cancel, start):
        """(per_element direct, seconds, fit details) of one target of the gather; keeps its RGB total.

        The gather's direct part is the shadow bake's, bit for bit (core/bake/bounces.py), and
        what the bounces were gathered from. A least-squares fit replaces the direct part by the
        fitted one (its own rays, as without bounces) and keeps the gathered bounces on top:
        total_c = fitted + (gathered total_c - gathered direct); the fit is for the direct
        light's sharp shadows, the bounced light is smooth. --denoise filters the direct and the
        RGB total with one set of weights (the direct's, so its direct is the bounce-free
        denoised bake's bit for bit)."""
        samples = target.samples
        count = samples.positions.shape[0]
        rows = slice(first_index, first_index + count)
        direct, total = bounced.direct[rows], bounced.total[rows]
        details = {"fit": "point"}
        if self.fit is not None and self.fit.fit != "point":
            # The gather's direct part is the point bake, bit for bit: the fit adds its samples only.
            fitted = bake_mesh_transfer(target.arrays, samples, self.occluder, settings, self.fit,
                                        first_index=first_index, should_cancel=should_cancel, workers=self.workers,
                                        trace=bake_transfer, traced_values=direct)
            self.traced_rays += fitted.rays
            total = total - direct[:, :, None] + fitted.per_point[:, :, None]
            direct, details = fitted.per_point, fitted.details
        if self.denoise:
            k = direct.shape[1]
            width = int(np.prod(total.shape[1:]))             # explicit: 0 rows cannot infer it
            both = denoise_mesh_transfer(np.hstack([direct, total.reshape(count, width)]), target.arrays, samples,
                                         settings.rays)
            direct, total = both[:, :k], both[:, k:].reshape(total.shape)
        self._keep_bounces(target, bounced, rows, total)
        return scatter_to_elements(direct, samples.element_to_point), time.perf_counter() - start, details

    def _keep_bounces(self, target, bounced, rows, total):
        """The RGB transfer ``total`` (p, k, 3) per element and the energy per bounce of one target's
        ``rows`` of the gather (as gathered: before a fit or the filter)."""
        # (an explicit width: an object with no traced points has 0 rows, which -1 cannot infer)
        rgb = scatter_to_elements(total.reshape(total.shape[0], int(np.prod(total.shape[1:]))),
                                  target.samples.element_to_point)
        self.rgb.append(rgb.reshape((-1,) + total.shape[1:]))
        # Mean T_0 per channel over the object's points, direct (index 0) then each bounce.
        self.bounce_energy[target.name] = [[json_number(x) for x in e.mean(axis=0)] if e.shape[0] else [0.0] * 3
                                           for e in bounced.bounce_energy[:, rows, :]]

    def _choose_window(self, transfers):
        """Window the light as ``window`` says (auto: searched over every target's transfer)."""
        self.unwindowed_light = self.light
        if self.window is None or self.light is None:
            return
        if self.window == AUTO_WINDOW:
            self.window_width = widest_nonnegative_width(np.concatenate(transfers), self.light)
            self.window_shape = "none" if self.window_width is None else AUTO_WINDOW_SHAPE
            self.light = apply_window(self.light, self.window_shape, self.window_width)
            bands = self.settings.bands
            if self.window_width is not None and self.window_width <= bands - 1:
                # A window narrower than the bands drops the top ones: say so, it changes the light a lot.
                factors = window_factors(bands, self.window_shape, self.window_width)
                dropped = [l for l in range(bands) if factors[l * l] == 0.0]
                kept = ", ".join(f"band {l} x {factors[l * l]:.2f}" for l in range(1, bands) if factors[l * l] > 0.0)
                self.notes.append(f"window auto: {self.window_shape} of width {self.window_width:.2f} keeps the "
                                  f"shading nonnegative by setting band(s) {', '.join(map(str, dropped))} of the light to 0"
                                  + (f" ({kept})" if kept else "") + "; --window none keeps the light as projected")
        else:
            self.window_shape = self.window
            self.light = apply_window(self.light, self.window)

    def check_settings(self):
        """Raise BakeInputError when the job cannot bake at its settings as they are now (the --target-error
        pilot changes them after the job was made; a texel bake checks its maps' memory). Nothing here."""

    def _settings_of(self, target):
        """(TransferSettings, CompressionSettings): the group's, or the target's own (the per-object
        preset of --target-error)."""
        return self.target_settings.get(target.name, (self.settings, self.compression))

    def _compress(self, target, vertices, per_element, seconds, details, should_cancel=None):
        """Metadata, the codec (packed methods), the surface error and the result of one traced target."""
        start = time.perf_counter()
        samples = target.samples
        settings, compression = self._settings_of(target)
        metadata = _metadata(target, settings, self.occluder, self.traversal)
        metadata.update(self.fingerprints[target.name], group_hash=self.group_hash)
        if self.window is not None:
            metadata["window"] = self.window
            if self.window_width is not None:
                metadata["window_width"] = self.window_width
        result = ObjectResult(target.name, vertices, samples.positions.shape[0], samples.domain, 0.0,
                              samples.degenerate)
        result.energy = energy_by_coefficient(per_element)
        self._note_if_dark_everywhere(target, per_element, samples.degenerate)
        if self.light is not None:
            result.negative_irradiance_share = negative_irradiance_share(
                per_element, light_rows(self.light, per_element.shape[1]))
            metadata["negative_irradiance_share"] = result.negative_irradiance_share
        result.fit = details
        metadata["fit"] = details["fit"]
        if "fit_choice" in details:
            metadata["fit_choice"] = details["fit_choice"]     # least squares: what the held-out choice kept
        if target.name in self.bounce_energy:
            result.energy_per_bounce = self.bounce_energy[target.name]
            metadata.update(bounces=int(self.bounce_settings.bounces),
                            bounces_done=int(self.bounce_result.bounces_done))
        metadata["denoise"] = bool(self.denoise)
        codes = decoded = None
        if compression.quantized:
            self.stage(f"compressing '{target.name}' ({compression.method})")
            codec = compression.design(per_element, self.light)
            codes, decoded, result.errors = compression_figures(per_element, codec, self.light)
            result.bytes_per_vertex = codec.bytes_per_vertex
            metadata["codec"] = codec.as_metadata()
            if compression.method != "auto":     # auto picks each field's kind itself ("quantizers")
                metadata["codec"]["quantizer"] = compression.quantizer
            # What the design was asked for, so that the glTF export designs its frame's codec the same way.
            metadata["codec"]["objective"] = compression.objective
            metadata["codec"]["budget"] = compression.budget
            # ID properties hold finite numbers only: exact results (inf dB) and missing
            # shaded figures (no light) are left out.
            metadata["errors"] = {k: float(v) for k, v in result.errors.items()
                                  if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)}
        rgb_codes = rgb_decoded = None
        if compression.quantized and len(self.writes) < len(self.rgb):
            rgb_codes, rgb_decoded = self._compress_rgb(target, self.rgb[len(self.writes)], compression, metadata,
                                                        result)
        self.clock.add("quantizing", time.perf_counter() - start)      # all but the surface error's own rays
        if self._measures_surface_error(target):
            result.surface_error = self.surface_error.measure(
                target.arrays, samples, per_element if decoded is None else decoded, self.occluder,
                settings, self.light, self.workers, should_cancel)
            # For the panel; ID properties hold no None (no light: no irradiance figure).
            metadata["surface_error"] = {k: v for k, v in result.surface_error.items() if v is not None}
        result.seconds = seconds + time.perf_counter() - start
        self.writes.append((target.mesh, samples.domain, per_element, metadata))
        self.packed.append(codes)
        self.decoded.append(decoded)
        self.rgb_packed.append(rgb_codes)
        self.rgb_decoded.append(rgb_decoded)
        self.results.append(result)
        if samples.degenerate:
            self.notes.append(f"object '{target.name}': {samples.degenerate} element(s) with no usable normal "
                              f"(loose vertices or degenerate faces) got zero transfer")

    def _measures_surface_error(self, target):
        """Whether the bake measures ``target``'s surface error: asked for, and the object has area to
        place points on (if not, a note names it)."""
        if self.surface_error is None:
            return False
        if not has_area(target.arrays.positions, target.arrays.triangles):
            self.notes.append(f"object '{target.name}': no surface error measured: every triangle has zero area")
            return False
        return True

    def _note_if_dark_everywhere(self, target, per_element, degenerate):
        """A note when an object's points see almost no sky at all (mean AO under DARK_MEAN_AO): inside a
        closed room that is right, but a closed mesh whose faces are wound inwards bakes so too (every
        ray from a point starts inside it), and nothing else would tell the user."""
        ao = per_element[:, 0] / AO_NORMALISER
        if ao.size <= degenerate:
            return
        mean = float(ao.sum() / (ao.size - degenerate))      # the degenerate elements' zeros left out
        if mean < DARK_MEAN_AO:
            self.dark_objects.append((target.name, mean))

    def _dark_objects_note(self):
        """One note for every object _note_if_dark_everywhere found (a closed room's walls are many)."""
        if not self.dark_objects:
            return
        shown = ", ".join(f"'{name}' ({mean:.3f})" for name, mean in self.dark_objects[:5])
        more = " ..." if len(self.dark_objects) > 5 else ""
        self.notes.append(f"{len(self.dark_objects)} object(s) dark everywhere (mean AO): {shown}{more}; where "
                          f"one is not inside something closed, its normals may point inwards (in Edit Mode, "
                          f"Mesh > Normals > Recalculate Outside)")

    def _compress_rgb(self, target, rgb, compression, metadata, result):
        """The RGB codes of one target's (e, k, 3) RGB transfer (core/codec/rgb_codecs.py) with the
        codec ``compression.rgb_codec`` names; their layout goes into the metadata ('rgb_codec')."""
        self.stage(f"compressing '{target.name}' RGB transfer ({compression.rgb_codec})")
        codec = design_rgb_codec(rgb, compression.rgb_codec, compression, self.light)
        codes = codec.encode(rgb)
        decoded = codec.decode(codes)
        metadata["rgb_codec"] = codec.as_metadata()
        result.rgb_codes = {"rgb_codec": codec.name, "rgb_bytes_per_vertex": codec.bytes_per_vertex,
                            "rgb_shaded_rms_percent": None, "rgb_shaded_max_percent": None}     # no light
        if self.light is not None:
            errors = rgb_shaded_errors(rgb, decoded, light_rows(self.light, rgb.shape[1]))
            result.rgb_codes.update({k: json_number(v) for k, v in errors.items()})
            metadata["rgb_codec"]["errors"] = {k: float(v) for k, v in errors.items() if np.isfinite(v)}
        return codes, decoded

    def record_light(self, light):
        """Record ``light`` (bands**2, 3) as the light the meshes were baked for, in their staleness
        fingerprints: the command line stores its windowed light on the scene after tracing (an
        automatic window needs the transfer) and records it here, between ``run`` and ``finish``."""
        digest = light_hash(light)
        group = group_hash(self._occluder_parts, [(t.samples.positions, t.samples.normals) for t in self.targets],
                           light)
        self.group_hash = group
        for metadata in self.written_metadata():
            metadata["light_hash"], metadata["group_hash"] = digest, group

    def written_metadata(self):
        """The metadata dicts ``finish`` will write, one per target (the texel bake keeps its own)."""
        return [metadata for _, _, _, metadata in self.writes]

    @without_huge_pages_during
    def finish(self):
        """Write every mesh's attributes (all or none) and give repaired objects their meshes."""
        self._dark_objects_note()
        self.stage("writing the attributes")
        with self.clock.stage("writing"):
            # A vertex bake replaces a texel bake of its meshes (scene/texel_images.py): the maps it named go
            # once every attribute is written and repaired objects have their meshes.
            replaced = previous_texel_images([t.mesh for t in self.targets] + [t.object.data for t in self.targets])
            write_bakes(self.writes, self.packed, self.decoded, self.rgb, self.rgb_packed, self.rgb_decoded)
            commit_targets(self.targets)
            remove_unnamed_images(replaced)
            for target in self.targets:
                release_preview_slots(target.object, texels=True)
                drop_replaced_previews(target.object.data, texels=True)
        seconds = time.perf_counter() - self.start      # reading, tracing and writing; no file I/O
        result = BakeResult(self.results, self.rays, seconds, self.occluder.name, self.notes, self.occluders,
                            dict(self.stages))
        result.bounces = self.bounce_settings.bounces
        if self.bounce_result is not None:
            result.bounces_done = self.bounce_result.bounces_done
            result.bounces_stopped_early = self.bounce_result.stopped_early
        return result

    def discard(self):
        discard_targets(self.targets)


def bake_objects(objects, depsgraph, settings, occluder_collection=None, make_single_user=False,
                 apply_modifiers=False, backend="auto", progress=None, should_cancel=None, workers=None,
                 compression=None, light=None, occluder_scope="scene", window=None, stage=None,
                 surface_error=None, fit=None, denoise=False, bounces=None, albedo=None,
                 traversal=DEFAULT_TRAVERSAL):
    """Bake ``objects`` as one group. Writes nothing unless every object's bake succeeded.

    occluder_scope : 'scene' (every visible object that renders casts shadows) or 'group'
    (only ``objects``); occluder_collection adds a collection's objects to either.
    settings : core.transfer.TransferSettings.
    compression : core.compression.CompressionSettings (default float: no packed codes).
    light : optional (bands**2, 3) light, for the shaded error figures of a quantized method.
    window : None (``light`` as given) or a window name / 'auto' applied to ``light`` (BakeJob).
    stage : optional callable(text), told when each stage begins (the command line's progress).
    surface_error : optional core.bake.surface_error.SurfaceErrorSettings: measure each object's
        surface error (extra rays, not counted in the bake's).
    fit : optional core.bake.fit_bake.FitSettings (default: the point bake).
    denoise : filter each object's traced transfer with its mesh neighbours (core/bake/denoise.py).
    bounces : core BounceSettings; albedo : optional (3,) override (BakeJob).
    traversal : 'watertight' (default) or 'fast', how Embree tests triangles (raytrace/traversal.py).
    progress : callable(points_done, points_total); should_cancel : callable() -> bool.
    Returns BakeResult. Raises BakeInputError (bad input), core.transfer.BakeCancelled.
    """
    job = BakeJob(objects, depsgraph, settings, occluder_collection, make_single_user, apply_modifiers,
                  backend, workers, compression, light, occluder_scope, window, stage, surface_error, fit, denoise,
                  bounces, albedo, traversal)
    return run_to_the_end(job, progress, should_cancel)


def run_to_the_end(job, progress=None, should_cancel=None):
    """``job.run`` then ``job.finish``, or ``job.discard`` on any failure or cancel; the BakeResult."""
    try:
        job.run(progress, should_cancel)
        return job.finish()
    except BaseException:
        job.discard()
        raise


def bake_record():
    """The version that baked and when (UTC): every bake's metadata, vertex or texel, has them."""
    return {"version": __version__,
            "baked_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def _metadata(target, settings, occluder, traversal=DEFAULT_TRAVERSAL):
    """The settings a mesh's bake records (mesh["shprt"]); a bake from before the traversal
    setting has no "traversal": it was watertight (embreex's robust default)."""
    return {
        "format": 1,
        "bands": settings.bands,
        "rays": settings.rays,
        "sampler": settings.sampler,
        "traversal": traversal,
        "seed": settings.seed,
        "offset_fraction": settings.offset_fraction,
        "offset_ulps": settings.offset_ulps,
        "domain": target.samples.domain,
        "backend": occluder.name,
        **bake_record(),
        "geometry_hash": geometry_hash(target.samples.positions, target.samples.normals),
    }

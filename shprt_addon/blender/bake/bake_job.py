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

import numpy as np

from ... import __version__
from ...core.codec.compression import CompressionSettings
from ...core.codec.metrics import (coefficient_errors, energy_by_coefficient, json_number,
                                   negative_irradiance_share, shaded_errors)
from ...core.bake.trace_points import scatter_to_elements
from ...core.bake.staleness import geometry_hash, group_hash
from ...core.bake.denoise import denoise_mesh_transfer
from ...core.bake.fit_bake import bake_mesh_transfer
from ...core.bake.transfer import bake_transfer
from ...raytrace.embree_occluder import EmbreeOccluder, embree_available
from ...raytrace.triangle_scene import TriangleScene, merge_triangle_sets
from ..scene.attributes import write_bakes
from ..scene.bake_inputs import BakeInputError, commit_targets, discard_targets, drop_zero_area, read_bake_inputs
from ..scene.staleness import bake_fingerprints, scene_light
from ..scene.light_store import light_rows

SLOW_BACKEND_WARNING = ("embreex is not available in this Python: baking with Blender's BVHTree, "
                        "which is tens of times slower; install the extension build that bundles embreex")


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

    def as_report(self):
        report = {"name": self.name, "vertices": self.vertices, "sample_points": self.points,
                  "domain": self.domain, "seconds": self.seconds, "degenerate_elements": self.degenerate,
                  "energy_by_coefficient": self.energy,
                  "negative_irradiance_share": self.negative_irradiance_share}
        if self.bytes_per_vertex is not None:
            report["bytes_per_vertex"] = self.bytes_per_vertex
            report.update({k: ([json_number(x) for x in v] if isinstance(v, list) else json_number(v))
                           for k, v in self.errors.items()})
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
    ``occluders`` (what cast shadows: the report's ``occluders`` dict)."""

    def __init__(self, objects, rays, seconds, backend, notes, occluders=None):
        self.objects, self.rays, self.seconds = objects, rays, seconds
        self.backend, self.notes, self.occluders = backend, notes, occluders


def make_occluder(triangle_scene, backend="auto"):
    """The fastest available back end (or the one named); returns (occluder, notes)."""
    if backend in ("auto", "embree") and embree_available():
        return EmbreeOccluder(triangle_scene), []
    if backend == "embree":
        raise BakeInputError("the embree back end was asked for, but embreex cannot be imported")
    from ...raytrace.bvhtree_occluder import BVHTreeOccluder
    return BVHTreeOccluder(triangle_scene), [SLOW_BACKEND_WARNING]


class BakeJob:
    """One bake in three phases, so that a modal operator can trace in a worker thread.

    ``prepare`` (main thread: reads Blender data, builds the occluder), ``run``
    (any thread: numpy and Embree only, no bpy; checks ``should_cancel`` between
    blocks), ``finish`` (main thread: writes every mesh at once, or none). ``discard``
    undoes ``prepare``'s repairs when the bake does not finish.
    """

    def __init__(self, objects, depsgraph, settings, occluder_collection=None, make_single_user=False,
                 apply_modifiers=False, backend="auto", workers=None, compression=None, light=None,
                 occluder_scope="scene", surface_error=None, fit=None, denoise=False):
        self.settings, self.workers = settings, workers
        self.fit = fit                       # core.bake.fit_bake.FitSettings or None (point)
        self.denoise = denoise               # core/bake/denoise.py's neighbour filter, or not
        # name -> (TransferSettings, CompressionSettings) for objects that differ from the group's
        # (--target-error's per-object preset); the group's light and bands are the same for all.
        self.target_settings = {}
        self.surface_error = surface_error   # SurfaceErrorSettings or None (off)
        self.compression = compression or CompressionSettings()
        self.light = light
        try:
            self.compression.check_bands(settings.bands)
        except ValueError as error:
            raise BakeInputError(str(error)) from None
        self.start = time.perf_counter()
        # Repairs (single-user copies, applied modifiers) make new meshes that the objects
        # get only once every attribute is written; any failure before deletes them.
        inputs = read_bake_inputs(objects, depsgraph, occluder_scope, occluder_collection, make_single_user,
                                  apply_modifiers)
        self.targets, self.notes = inputs.targets, inputs.notes
        try:
            self.occluder = self._build_occluder(inputs, backend)
            self.fingerprints = bake_fingerprints([t.object for t in self.targets], depsgraph, occluder_scope,
                                                  occluder_collection)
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

    def _build_occluder(self, inputs, backend):
        vertices, triangles = merge_triangle_sets(inputs.occluder_parts)
        # The targets' parts come first; their degenerate masks are already measured.
        kept, dropped = drop_zero_area(vertices, triangles, [t.arrays.degenerate for t in self.targets])
        if dropped:
            self.notes.append(f"{dropped} zero-area triangle(s) ignored as occluders")
            if kept.shape[0] == 0:
                raise BakeInputError("every triangle of the bake has zero area")
        scene = TriangleScene(vertices, kept)
        inputs.census.triangles = int(kept.shape[0])
        occluder, backend_notes = make_occluder(scene, backend)
        self.notes += backend_notes
        return occluder

    @property
    def rays(self):
        traced = getattr(self, "traced_rays", None)      # set by run(): a least-squares fit's own plan
        return self.total_points * self.settings.rays if traced is None else traced

    def run(self, progress=None, should_cancel=None):
        """Trace and compress every target (no bpy here: safe in a worker thread)."""
        done_before = [0]

        def target_progress(done, _count):
            if progress is not None:
                progress(done_before[0] + done, self.total_points)

        first_index = 0
        self.traced_rays = 0
        for target, vertices in zip(self.targets, self.vertex_counts):
            start = time.perf_counter()
            samples = target.samples
            # The group's settings, or this object's own (the per-object preset of --target-error).
            settings, compression = self.target_settings.get(target.name, (self.settings, self.compression))
            fitted = bake_mesh_transfer(target.arrays, samples, self.occluder, settings, self.fit,
                                        first_index=first_index, progress=target_progress,
                                        should_cancel=should_cancel, workers=self.workers, trace=bake_transfer)
            per_point = fitted.per_point
            self.traced_rays += fitted.rays
            if self.denoise:
                per_point = denoise_mesh_transfer(per_point, target.arrays, samples, settings.rays)
            per_element = scatter_to_elements(per_point, samples.element_to_point)
            metadata = _metadata(target, settings, self.occluder)
            metadata.update(self.fingerprints[target.name], group_hash=self.group_hash)
            result = ObjectResult(target.name, vertices, samples.positions.shape[0], samples.domain, 0.0,
                                  samples.degenerate)
            result.energy = energy_by_coefficient(per_element)
            if self.light is not None:
                result.negative_irradiance_share = negative_irradiance_share(
                    per_element, light_rows(self.light, per_element.shape[1]))
                metadata["negative_irradiance_share"] = result.negative_irradiance_share
            result.fit = fitted.details
            metadata["fit"] = fitted.details["fit"]
            metadata["denoise"] = bool(self.denoise)
            codes = decoded = None
            if compression.quantized:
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
            if self.surface_error is not None:
                result.surface_error = self.surface_error.measure(
                    target.arrays, samples, per_element if decoded is None else decoded, self.occluder,
                    settings, self.light, self.workers, should_cancel)
                # For the panel; ID properties hold no None (no light: no irradiance figure).
                metadata["surface_error"] = {k: v for k, v in result.surface_error.items() if v is not None}
            result.seconds = time.perf_counter() - start
            self.writes.append((target.mesh, samples.domain, per_element, metadata))
            self.packed.append(codes)
            self.decoded.append(decoded)
            self.results.append(result)
            if samples.degenerate:
                self.notes.append(f"object '{target.name}': {samples.degenerate} element(s) with no usable normal "
                                  f"(loose vertices or degenerate faces) got zero transfer")
            first_index += samples.positions.shape[0]
            done_before[0] += samples.positions.shape[0]

    def finish(self):
        """Write every mesh's attributes (all or none) and give repaired objects their meshes."""
        write_bakes(self.writes, self.packed, self.decoded)
        commit_targets(self.targets)
        seconds = time.perf_counter() - self.start      # reading, tracing and writing; no file I/O
        return BakeResult(self.results, self.rays, seconds, self.occluder.name, self.notes, self.occluders)

    def discard(self):
        discard_targets(self.targets)


def bake_objects(objects, depsgraph, settings, occluder_collection=None, make_single_user=False,
                 apply_modifiers=False, backend="auto", progress=None, should_cancel=None, workers=None,
                 compression=None, light=None, occluder_scope="scene", surface_error=None, fit=None,
                 denoise=False):
    """Bake ``objects`` as one group. Writes nothing unless every object's bake succeeded.

    occluder_scope : 'scene' (every visible object that renders casts shadows) or 'group'
    (only ``objects``); occluder_collection adds a collection's objects to either.
    settings : core.transfer.TransferSettings.
    compression : core.compression.CompressionSettings (default float: no packed codes).
    light : optional (bands**2, 3) light, for the shaded error figures of a quantized method.
    surface_error : optional core.bake.surface_error.SurfaceErrorSettings: measure each object's
        surface error (extra rays, not counted in the bake's).
    fit : optional core.bake.fit_bake.FitSettings (default: the point bake).
    denoise : filter each object's traced transfer with its mesh neighbours (core/bake/denoise.py).
    progress : callable(points_done, points_total); should_cancel : callable() -> bool.
    Returns BakeResult. Raises BakeInputError (bad input), core.transfer.BakeCancelled.
    """
    job = BakeJob(objects, depsgraph, settings, occluder_collection, make_single_user, apply_modifiers,
                  backend, workers, compression, light, occluder_scope, surface_error, fit, denoise)
    try:
        job.run(progress, should_cancel)
        return job.finish()
    except BaseException:
        job.discard()
        raise


def _metadata(target, settings, occluder):
    return {
        "format": 1,
        "bands": settings.bands,
        "rays": settings.rays,
        "sampler": settings.sampler,
        "seed": settings.seed,
        "offset_fraction": settings.offset_fraction,
        "offset_ulps": settings.offset_ulps,
        "domain": target.samples.domain,
        "backend": occluder.name,
        "version": __version__,
        "baked_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "geometry_hash": geometry_hash(target.samples.positions, target.samples.normals),
    }

"""A bake into texels: the transfer at every covered texel of a UV map, into images (``bake --target texels``).

The same job as a vertex bake (bake_job.py: the same objects, occluders, back end,
settings and estimator), with the traced points the texels' instead of the
vertices': for each tile of rows (core/texels/coverage.py) the samples' positions
and normals are interpolated on their triangles (core/texels/texel_points.py), the
normal perturbed where a material has a tangent-space normal map
(core/texels/normal_maps.py), and traced by core bake_transfer with indices of
their own (deterministic and the same in any tiling). Every island then grows
by the margin (core/texels/dilation.py), and the maps are written as images
(scene/texel_images.py), all of them or none.

With bounces (``--bounces N``) the whole ray scene's vertices are baked first with N - 1
bounces (core/bake/bounces.py, every point and back twin kept; none of it is written to any
mesh), and each texel sample gathers once more from them over its own shadow-pass rays
(core/bake/bounce_at_points.py): its direct transfer goes into the float maps
<object>_SHPRT_T*, as without bounces, and its total with N bounces into the RGB maps
<object>_SHPRT_TR*, _TG*, _TB*.

Vertex bakes have no normal-map perturbation: a vertex has one normal.
"""

import time

import numpy as np

from ...core.texels.coverage import UVTriangles, default_tile_rows, rasterise_tiles
from ...core.texels.dilation import dilation_sources
from ...core.bake.surface_error import REFERENCE_SEED_OFFSET, SURFACE_ERROR_STREAM, surface_error_figures
from ...core.sampling.surface_points import area_uniform_points
from ...core.texels.maps import (FloatMapArrays, float_map_names, nearest_texels, packed_map_bytes, packed_map_names,
                                 sample_maps_bilinear)
from ...core.texels.texel_codes import design_transfer, encode_in_blocks, encode_rgb_in_blocks
from ...core.texels.texel_denoise import denoise_texels
from ...core.texels.texel_memory import memory_refusal
from ...core.codec.rgb_codecs import design_rgb_codec
from ...core.texels.normal_maps import perturbed_normals, sample_bilinear
from ...core.texels.texel_points import (face_normals, interpolate, sample_indices, sample_points, sample_uvs,
                                         texel_index_base, texel_means, towards_centroid)
from ...core.bake.transfer import TransferSettings, bake_transfer
from ...core.bake.huge_pages import without_huge_pages_during
from ...core.bake.bounce_at_points import gather_at_points
from ...core.bake.bounces import BounceSettings, bake_with_bounces
from ...core.codec.metrics import json_number
from ...core.texels.maps import RGB_CHANNELS, rgb_code_map_names, rgb_map_names
from ..scene.bake_inputs import BakeInputError
from ..scene.materials import drop_replaced_previews, release_preview_slots
from ..scene.texel_images import TexelMap, commit_texel_bakes, previous_texel_images, remove_unnamed_images
from ..scene.texel_inputs import TexelInputError, check_uv_map, read_texel_inputs
from .bake_job import BakeJob, ObjectResult, bake_record, run_to_the_end

#: Overlap warnings name at most this many faces.
FACES_NAMED = 8


class _SurfaceSamples:
    """Surface-error points in the shape _perturb reads a tile's samples: triangle (n,), barycentrics (n, 3)."""

    def __init__(self, triangle, barycentrics):
        self.triangle, self.barycentrics = triangle, barycentrics


def _check_memory(texels, bands, bounces):
    """BakeInputError when the float maps of a bake of ``texels`` at ``bands`` exceed the machine's memory."""
    refusal = memory_refusal(texels.width, texels.height, bands, bounces)
    if refusal:
        raise BakeInputError(refusal)


class TexelResult(ObjectResult):
    """ObjectResult with the texel bake's figures (the report's objects entries gain them)."""

    def as_report(self):
        report = super().as_report()
        report.update(self.texels)
        report.setdefault("fit", "point")          # texels are traced where they are (no --fit)
        return report


class TexelBakeJob(BakeJob):
    """BakeJob whose points are texels. ``texels``: core.texels.texel_settings.TexelSettings;
    ``image_folder``: where --save-images writes the maps (None: packed into the .blend)."""

    @without_huge_pages_during
    def __init__(self, objects, depsgraph, settings, texels, image_folder=None, **job_options):
        self.texel_settings, self.image_folder = texels, image_folder
        # Checked before the occluders are built: a missing or tiled UV map is cheap to find.
        try:
            self.uv_names = {obj.name: check_uv_map(obj, texels.uv) for obj in objects if obj.type == 'MESH'}
        except TexelInputError as error:
            raise BakeInputError(str(error)) from None
        bounces = job_options.get("bounces")
        _check_memory(texels, settings.bands, bounces.bounces if bounces is not None else 0)
        super().__init__(objects, depsgraph, settings, **job_options)
        try:
            with self.clock.stage("reading"):
                self.inputs = [read_texel_inputs(t.object, depsgraph, self.uv_names[t.name],
                                                 t.arrays.triangles.shape[0],
                                                 t.object.evaluated_get(depsgraph).matrix_world) for t in self.targets]
        except TexelInputError as error:
            self.discard()
            raise BakeInputError(str(error)) from None
        except BaseException:
            self.discard()
            raise
        for inputs in self.inputs:
            self.notes += inputs.notes
        self.maps = []
        self.total_points = texels.width * texels.height * len(self.targets)   # progress counts texel rows
        self.samples_traced = 0
        self.sample_rays = 0                 # the texel samples' rays (each object's own rays per sample)
        self.vertex_rays = 0                 # with bounces: the vertex gather's rays
        self.vertex_bounces = None           # with bounces: its BounceResult

    @property
    def rays(self):
        return self.sample_rays + self.vertex_rays

    def check_settings(self):
        """The float maps at the bands chosen since the job was made (--target-error) must fit in memory
        too: checked before the trace, as the bands given were before the scene was read."""
        _check_memory(self.texel_settings, self.settings.bands, self.bounce_settings.bounces)

    def _vertex_sources(self, should_cancel):
        """GatherSources of every vertex of the ray scene with N - 1 bounces: what a texel sample's
        hits read in its gather of bounce N (nothing of it is written to a mesh)."""
        points, albedo = self.gather
        before = self.bounce_settings.bounces - 1
        self.stage(f"gathering {before} diffuse bounce(s) at the {points.positions.shape[0]:,} points of the "
                   f"ray scene, for the texels' last bounce")
        self.vertex_bounces = bake_with_bounces(points, 0, self.occluder, self.settings,
                                                BounceSettings(before, self.bounce_settings.tolerance), albedo,
                                                workers=self.workers, should_cancel=should_cancel, all_rows=True)
        self.vertex_rays = self.vertex_bounces.rays
        return self.vertex_bounces.sources

    @without_huge_pages_during
    def run(self, progress=None, should_cancel=None):
        """Trace every target's texels, dilate and (for quantized methods) encode them; no bpy here."""
        ts = self.texel_settings
        texel_count = ts.width * ts.height
        sources = None
        if self.bounce_settings.bounces > 0:
            with self._traced():
                sources = self._vertex_sources(should_cancel)
        rays = sorted({self._settings_of(target)[0].rays for target in self.targets})
        self.stage(f"tracing the texels of {len(self.targets)} object(s) ({ts.width} x {ts.height}, "
                   f"{'/'.join(map(str, rays)) or self.settings.rays} rays per sample)")
        for number, (target, inputs) in enumerate(zip(self.targets, self.inputs)):
            start = time.perf_counter()
            # The group's settings, or the object's own (--target-error's per-object preset: its rays and
            # method; the bands are the group's).
            settings, compression = self._settings_of(target)
            arrays = target.arrays
            corner_positions = arrays.positions[arrays.triangles]
            corner_normals = arrays.corner_normals[arrays.triangle_corners]
            corner_spacing = arrays.spacing[arrays.triangles][..., None]        # (t, 3, 1): the lift's scale
            tris = UVTriangles(inputs.uv_triangles, ts.width, ts.height)
            maps = FloatMapArrays(texel_count, settings.bands ** 2)
            covered = np.zeros(texel_count, dtype=bool)
            rgb = None if sources is None else [FloatMapArrays(texel_count, maps.coefficients) for _ in RGB_CHANNELS]
            layers = 0 if sources is None else sources.energy.shape[0] + 1
            energy_sums = np.zeros((layers, 3))
            overlaps, traced, unusable = [], 0, 0
            # --denoise: each texel's mean sample position and normal (the one it was traced with),
            # float32 to keep a large map's cost at 24 bytes a texel (core/texels/texel_denoise.py).
            where = np.zeros((texel_count, 2, 3), dtype=np.float32) if self.denoise else None
            with self._traced():         # the tiles' rays and their projection
                rows = default_tile_rows(ts.width, ts.samples)
                for tile in rasterise_tiles(tris, ts.width, ts.height, ts.samples, tile_rows=rows):
                    if tile.sample_texel.size:
                        positions, normals, usable = sample_points(corner_positions, corner_normals, tile.triangle,
                                                                   tile.barycentrics)
                        surface = face_normals(corner_positions, tile.triangle, normals)
                        spacing = interpolate(corner_spacing, tile.triangle, tile.barycentrics)[:, 0]
                        inward = towards_centroid(corner_positions, tile.triangle, positions, surface)
                        normals = self._perturb(inputs, tile, normals, usable)
                        per_sample = np.zeros((positions.shape[0], maps.coefficients))
                        if sources is not None:
                            k = maps.coefficients
                            rgb_sample = np.zeros((positions.shape[0], 3, k))
                            energy_sample = np.zeros((positions.shape[0], layers, 3))
                            if np.any(usable):
                                bounced = gather_at_points(
                                    positions[usable], normals[usable], self.occluder, settings, sources,
                                    self.gather[1], sample_indices(tile, number)[usable], workers=self.workers,
                                    should_cancel=should_cancel, surface_normals=surface[usable],
                                    spacing=spacing[usable], inward=inward[usable])
                                per_sample[usable] = bounced.direct
                                rgb_sample[usable] = bounced.total.transpose(0, 2, 1)
                                energy_sample[usable] = bounced.energy.transpose(1, 0, 2)
                            means = texel_means(tile, rgb_sample.reshape(-1, 3 * k)).reshape(-1, 3, k)
                            for c, channel in enumerate(rgb):
                                channel.write(tile.texels, means[:, c])
                            energy_sums += texel_means(tile, energy_sample.reshape(-1, layers * 3)).sum(
                                axis=0).reshape(layers, 3)
                        elif np.any(usable):
                            per_sample[usable] = bake_transfer(
                                positions[usable], normals[usable], self.occluder, settings,
                                indices=sample_indices(tile, number)[usable], surface_normals=surface[usable],
                                spacing=spacing[usable], inward=inward[usable],
                                workers=self.workers,
                                should_cancel=should_cancel)
                        maps.write(tile.texels, texel_means(tile, per_sample))
                        if where is not None:
                            where[tile.texels] = texel_means(tile, np.hstack([positions, normals])).reshape(-1, 2, 3)
                        covered[tile.texels] = True
                        overlaps.append(tile.overlaps)
                        traced += int(usable.sum())
                        unusable += int((~usable).sum())
                    if progress is not None:
                        progress(number * texel_count + tile.rows[1] * ts.width, self.total_points)
                self.samples_traced += traced
                self.sample_rays += traced * settings.rays
                if where is not None:
                    self._denoise(maps, rgb, covered, where, settings.rays)
                    del where
            after_tracing, surface_seconds = time.perf_counter(), 0.0
            source = dilation_sources(covered.reshape(ts.height, ts.width), ts.margin).ravel()
            filled = source >= 0
            result = TexelResult(target.name, len(target.mesh.vertices), traced, "TEXEL", 0.0, unusable)
            result.energy = maps.energy()
            maps.dilate(source)
            images = [TexelMap(name, pixels, ts.width, ts.height) for name, pixels in
                      zip(float_map_names(target.name, maps.coefficients), maps.maps)]
            rgb_names, rgb_names_all, rgb_code_maps, rgb_codec_metadata = [], [], {}, None
            if rgb is not None:
                if compression.quantized:
                    rgb_code_maps, rgb_codec_metadata = self._rgb_code_maps(target, rgb, covered, source, result, compression)
                    images += [image for stream in rgb_code_maps.values() for image in stream]
                for names, channel in zip(rgb_map_names(target.name, maps.coefficients), rgb):
                    channel.dilate(source)
                    images += [TexelMap(name, pixels, ts.width, ts.height) for name, pixels in zip(names, channel.maps)]
                    rgb_names += names
                rgb_code_maps = {stream: [image.name for image in stream_maps]
                                 for stream, stream_maps in rgb_code_maps.items()}
                rgb_names_all = rgb_names + [n for names in rgb_code_maps.values() for n in names]
                del rgb
                # Mean T_0 per channel over the covered texels, direct then each bounce (as for vertices).
                result.energy_per_bounce = [[json_number(x) for x in row / max(1, int(covered.sum()))]
                                            for row in energy_sums]
            codec_metadata = codec = all_codes = None
            if compression.quantized:
                # In bounded memory (core/texels/texel_codes.py): designed on at most DESIGN_TEXELS
                # texels, encoded block by block, the codes dilated in place (covered texels are
                # the only sources and are never overwritten).
                covered_index = np.flatnonzero(covered)
                values = lambda positions: maps.values(covered_index[positions])
                codec = compression.design(design_transfer(values, covered_index.size), self.light)
                codes, result.errors = encode_in_blocks(values, covered_index.size, codec, self.light)
                result.bytes_per_vertex = codec.bytes_per_vertex
                all_codes = np.zeros((texel_count, codes.shape[1]), dtype=np.uint8)
                all_codes[covered_index] = codes
                del codes, covered_index
                grown = np.flatnonzero(filled & ~covered)
                all_codes[grown] = all_codes[source[grown]]
                images += [TexelMap(name, pixels, ts.width, ts.height) for name, pixels in
                           zip(packed_map_names(target.name, all_codes.shape[1]), packed_map_bytes(all_codes))]
                codec_metadata = codec.as_metadata()
            if self._measures_surface_error(target):
                surface_start = time.perf_counter()
                result.surface_error = self._surface_error(number, target, inputs, maps, codec, all_codes,
                                                           should_cancel, settings)
                surface_seconds = time.perf_counter() - surface_start
            del all_codes
            pairs = np.unique(np.concatenate(overlaps), axis=0) if overlaps else np.zeros((0, 2), np.int64)
            faces = self._overlap_faces(target, pairs)
            if faces:
                shown = ", ".join(str(f) for f in faces[:FACES_NAMED]) + (" ..." if len(faces) > FACES_NAMED else "")
                self.notes.append(f"object '{target.name}': UV map '{inputs.uv_name}' overlaps itself: faces "
                                  f"{shown} share texels ({len(faces)} faces); each overlapping texel holds one "
                                  f"face's transfer")
            result.texels = {"target": "texels", "uv_map": inputs.uv_name, "resolution": [ts.width, ts.height],
                             "texel_samples": ts.samples, "dilate": ts.margin,
                             "covered_texels": int(covered.sum()), "filled_texels": int(filled.sum()),
                             "overlapping_faces": faces, "maps": [m.name for m in images if m.name not in rgb_names_all],
                             "normal_maps": sorted(nm.material for nm in inputs.normal_maps.values())}
            if rgb_names:
                result.texels["rgb_maps"] = rgb_names
            if rgb_code_maps:
                result.texels["rgb_code_maps"] = rgb_code_maps
            result.seconds = time.perf_counter() - start
            metadata = {"target": "texels", "uv_map": inputs.uv_name, "uv_hash": inputs.uv_hash,
                        "resolution": [ts.width, ts.height],
                        "texel_samples": ts.samples, "dilate": ts.margin, "bands": settings.bands,
                        "rays": settings.rays, "sampler": settings.sampler, "traversal": self.traversal,
                        "seed": settings.seed, "denoise": bool(self.denoise),
                        "maps": [m.name for m in images if m.name not in rgb_names_all]}
            # What the staleness check reads (scene/staleness.py stale_reason), as a vertex bake records
            # it: the object's and the group's inputs, the light, the occluders (and with bounces the colours).
            metadata.update(bake_record(), **self.fingerprints[target.name], group_hash=self.group_hash)
            if rgb_names:
                metadata.update(rgb_maps=rgb_names, bounces=int(self.bounce_settings.bounces),
                                bounces_done=int(self.vertex_bounces.bounces_done) + 1)
            if rgb_codec_metadata is not None:
                metadata.update(rgb_codec=rgb_codec_metadata, rgb_code_maps=rgb_code_maps)
            if codec_metadata is not None:
                metadata["codec"] = codec_metadata
            if result.surface_error is not None:      # for the panel; ID properties hold no None
                metadata["surface_error"] = {k: v for k, v in result.surface_error.items() if v is not None}
            self.maps.append((target, images, metadata))
            self.results.append(result)
            # Dilation, the codes and their figures, the metadata: the quantizing stage (as for vertices,
            # without the surface error's own rays).
            self.clock.add("quantizing", time.perf_counter() - after_tracing - surface_seconds)

    def _denoise(self, maps, rgb, covered, where, rays):
        """--denoise: filter the covered texels' transfer (and with bounces the RGB totals, with the same
        weights, as the vertex bake filters them together) over their map neighbours, in place."""
        ts = self.texel_settings
        index = np.flatnonzero(covered)
        channels = [maps] + ([] if rgb is None else list(rgb))
        values = np.hstack([channel.values(index) for channel in channels])
        filtered = denoise_texels(values, where[index, 0], where[index, 1], index, ts.width, ts.height, rays)
        k = maps.coefficients
        for number, channel in enumerate(channels):
            channel.write(index, filtered[:, number * k:(number + 1) * k])

    def _rgb_code_maps(self, target, rgb, covered, source, result, compression):
        """({stream: [TexelMap]} code maps of one target's RGB maps, the RGB codec's metadata): the RGBCodec
        (core/codec/rgb_codecs.py, --rgb-codec) designed on the texel design set, the covered texels encoded
        block by block (core/texels/texel_codes.py), the codes dilated as the direct codes are."""
        ts, k = self.texel_settings, rgb[0].coefficients
        covered_index = np.flatnonzero(covered)
        values = lambda positions: np.stack([channel.values(covered_index[positions]) for channel in rgb], axis=2)
        design = design_transfer(lambda positions: values(positions).reshape(len(positions), -1),
                                 covered_index.size).reshape(-1, k, 3)
        codec = design_rgb_codec(design, compression.rgb_codec, compression, self.light)
        del design
        codes, errors = encode_rgb_in_blocks(values, covered_index.size, codec,
                                             None if self.light is None else np.asarray(self.light))
        metadata = codec.as_metadata()
        result.rgb_codes = {"rgb_codec": codec.name, "rgb_bytes_per_vertex": codec.bytes_per_vertex,
                            "rgb_shaded_rms_percent": None, "rgb_shaded_max_percent": None}
        if errors:
            result.rgb_codes.update({key: json_number(value) for key, value in errors.items()})
            metadata["errors"] = {key: float(value) for key, value in errors.items() if np.isfinite(value)}
        grown = np.flatnonzero((source >= 0) & ~covered)
        maps = {}
        for stream, packed in codes.items():
            full = np.zeros((covered.size, packed.shape[1]), dtype=np.uint8)
            full[covered_index] = packed
            full[grown] = full[source[grown]]
            maps[stream] = [TexelMap(name, pixels, ts.width, ts.height) for name, pixels in
                            zip(rgb_code_map_names(target.name, stream, packed.shape[1]), packed_map_bytes(full))]
        return maps, metadata

    def _surface_error(self, number, target, inputs, maps, codec, codes, should_cancel, settings):
        """The report's surface_error of one target's maps: the transfer a renderer reads at random
        surface points (the float maps filtered bilinearly; for a packed method the decoded code of
        the nearest texel, as the code maps are fetched) against a reference traced there, each
        point traced as a texel sample is (its normal perturbed by the normal map, the same ray
        offsets) with the reference's rays and seed (core/bake/surface_error.py)."""
        ts, arrays, se = self.texel_settings, target.arrays, self.surface_error
        corner_positions = arrays.positions[arrays.triangles]
        corner_normals = arrays.corner_normals[arrays.triangle_corners]
        triangle, barycentrics = area_uniform_points(arrays.positions, arrays.triangles, se.points,
                                                     settings.seed, stream=SURFACE_ERROR_STREAM)
        positions, normals, usable = sample_points(corner_positions, corner_normals, triangle, barycentrics)
        points = _SurfaceSamples(triangle[usable], barycentrics[usable])
        positions, normals = positions[usable], normals[usable]
        surface = face_normals(corner_positions, points.triangle, normals)
        spacing = interpolate(arrays.spacing[arrays.triangles][..., None], points.triangle, points.barycentrics)[:, 0]
        inward = towards_centroid(corner_positions, points.triangle, positions, surface)
        normals = self._perturb(inputs, points, normals, np.ones(positions.shape[0], dtype=bool))
        reference_settings = TransferSettings(bands=settings.bands, rays=se.reference_rays, sampler="fibonacci",
                                              seed=(int(settings.seed) + REFERENCE_SEED_OFFSET) % 2 ** 63)
        reference = bake_transfer(positions, normals, self.occluder, reference_settings,
                                  indices=texel_index_base(number) + np.arange(positions.shape[0]),
                                  surface_normals=surface, spacing=spacing, inward=inward, workers=self.workers,
                                  should_cancel=should_cancel)
        uv = sample_uvs(inputs.uv_triangles, points.triangle, points.barycentrics)
        if codes is None:
            stored = sample_maps_bilinear(maps.maps, ts.width, ts.height, uv, maps.coefficients)
        else:
            stored = codec.decode(codes[nearest_texels(uv, ts.width, ts.height)])
        figures = surface_error_figures(stored, reference, self.light)
        return {"points": figures["points"], "reference_rays": se.reference_rays, "ao_rms": figures["ao_rms"],
                "irradiance_rms_percent": figures["irradiance_rms_percent"]}

    def _perturb(self, inputs, tile, normals, usable):
        if not inputs.normal_maps:
            return normals
        out = normals.copy()
        materials = inputs.material_index[tile.triangle]
        uv = sample_uvs(inputs.uv_triangles, tile.triangle, tile.barycentrics)
        for slot, normal_map in inputs.normal_maps.items():
            pick = usable & (materials == slot)
            if not np.any(pick):
                continue
            tangent_corners, sign_corners = inputs.tangents[normal_map.uv_map or inputs.uv_name]
            tangents = interpolate(tangent_corners, tile.triangle[pick], tile.barycentrics[pick])
            signs = interpolate(sign_corners[..., None], tile.triangle[pick], tile.barycentrics[pick])[:, 0]
            colours = sample_bilinear(normal_map.pixels, uv[pick])
            out[pick] = perturbed_normals(normals[pick], tangents, np.sign(signs), colours, normal_map.strength)
        return out

    def written_metadata(self):
        return [metadata for _, _, metadata in self.maps]

    @staticmethod
    def _overlap_faces(target, pairs):
        """Sorted polygon indices of the triangles in overlapping pairs."""
        if pairs.shape[0] == 0:
            return []
        mesh = target.object.data
        mesh.calc_loop_triangles()
        polygon = np.empty(len(mesh.loop_triangles), dtype=np.int32)
        mesh.loop_triangles.foreach_get("polygon_index", polygon)
        tris = np.unique(pairs.ravel())
        tris = tris[tris < polygon.size]
        return sorted(int(p) for p in np.unique(polygon[tris]))

    @without_huge_pages_during
    def finish(self):
        """Write every map (all or none) and the metadata; give repaired objects their meshes."""
        from ..scene.bake_inputs import commit_targets
        from .bake_job import BakeResult
        # Code maps first: their byte / 255 float32 copy (268 MB at 4096^2) is then made before the
        # float maps' packed OpenEXR data exists, not on top of it (docs/NOTES-texels.md).
        images = sorted((image for _, maps, _ in self.maps for image in maps), key=lambda image: image.is_float)
        for image in images:
            if image.is_float and not all(np.all(np.isfinite(rows)) for rows in np.array_split(image.pixels, 64)):
                raise FloatingPointError(f"image '{image.name}': the bake produced NaN or Inf; nothing was written")
        self.stage("writing the maps")
        with self.clock.stage("writing"):
            # All or none: every map under a staging name first; only then does each mesh's texel bake
            # replace its bake of either kind (scene/texel_images.py commit_texel_bakes).
            replaced = previous_texel_images([t.mesh for t in self.targets] + [t.object.data for t in self.targets])
            self.written = commit_texel_bakes([(target.mesh, metadata) for target, _, metadata in self.maps],
                                              images, self.image_folder)
            commit_targets(self.targets)
            remove_unnamed_images(replaced)          # the previous bake's maps that this one did not write again
            for target in self.targets:
                release_preview_slots(target.object, texels=False)
                drop_replaced_previews(target.object.data, texels=False)
        seconds = time.perf_counter() - self.start
        result = BakeResult(self.results, self.rays, seconds, self.occluder.name, self.notes, self.occluders,
                            dict(self.stages))
        result.bounces = self.bounce_settings.bounces
        if self.vertex_bounces is not None:
            # The texels' own gather is the last bounce; the vertices' tolerance may have stopped before.
            result.bounces_done = self.vertex_bounces.bounces_done + 1
            result.bounces_stopped_early = self.vertex_bounces.stopped_early
        return result


def bake_texels(objects, depsgraph, settings, texels, image_folder=None, progress=None, should_cancel=None,
                **job_options):
    """Bake ``objects`` into texel maps as one group (bake_job.bake_objects' options). Returns BakeResult."""
    job = TexelBakeJob(objects, depsgraph, settings, texels, image_folder, **job_options)
    return run_to_the_end(job, progress, should_cancel)

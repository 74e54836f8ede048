"""glTF import of shprt's data through the Blender importer's add-on hooks.

The importer (io_scene_gltf2) calls ``glTF2ImportUserExtension`` found on each enabled
add-on's module (shprt_addon/__init__.py hands it this class), hook by hook, each with
the parsed glTF last. Without this hook Blender 5.0's importer fails on a quantized
shprt file: it keeps custom attribute names in a set but starts their arrays in the
primitive's order, so a VEC4 ``_SHPRT_Q`` lands on a VEC3 ``_SHPRT_T`` slot ("all the
input array dimensions ... must match") unless the set's order (string hashing) happens
to keep the widths apart, and then it turns the UNSIGNED_BYTE VEC4 codes into BYTE_COLOR
values in [0, 1]. So:

- ``gather_import_mesh_before_hook``: a mesh whose extras carry ``shprt`` has its
  ``_SHPRT_*`` accessors taken off its primitives before the importer reads them (and
  ``COLOR_0`` too where it is shprt's ambient occlusion, so no vertex-colour material
  is made for it); 'Merge Vertices' is turned off for that mesh, so each glTF vertex
  stays one Blender vertex and keeps its own data.
- ``gather_import_mesh_after_hook``: the importer's vertex order is rebuilt (per
  primitive, the sorted distinct indices, one primitive after another: what its
  mesh.py does), the accessors are read in that order and put back on the primitives,
  and the mesh gets what a bake would give it, in Blender's frame: ``SHPRT_T*`` and
  ``SHPRT_AO`` (the transfer turned back by the inverse SH rotation), and for a quantized
  file ``SHPRT_Q*`` / ``SHPRT_D*`` re-encoded in Blender's frame with the file's method,
  quantizer, budget and objective, and the bake metadata. Beside them it keeps the
  file's own glTF-frame values (``SHPRT_GLTF_T*`` and ``SHPRT_GLTF_AO`` as float vectors, ``SHPRT_GLTF_Q*``
  and the extras as JSON in the metadata), so that exporting the mesh again, unchanged,
  writes exactly the file's numbers: a turn there and back in float32 would not.
- ``gather_import_scene_before_hook``: ``scenes[0].extras.shprt_light`` becomes the
  scene's stored light (Blender frame) when the scene has none, and ``shprt_light_sources``
  its stored sources (with the file's toggles and factors; the world's part is the total
  minus the enabled sources x factor); unchanged, both are exported again as the file had them.
  A mesh's own light (``meshes[i].extras.shprt_light_sources``, ``--light-centre object``)
  becomes its ``mesh["shprt_light"]`` record again (``gather_import_scene_after_nodes_hook``).
- ``gather_import_scene_after_nodes_hook``: once the objects exist, each imported baked
  mesh gets its fingerprints (scene/staleness.py), as a bake of the object alone: it
  goes stale when the object or the stored light changes.

Warnings go to the importer's log.
"""

import datetime
import json
import os

import numpy as np

import bpy

from ...core.bands import bands_from_n_coeffs
from ...core.bake.staleness import geometry_hash
from ...core.bake.transfer import AO_NORMALISER
from ...core.codec.metrics import coefficient_errors, shaded_errors
from ...core.sh.convolution import irradiance_range
from ...core.sh.rotation import sh_rotation_matrix
from ..scene.attributes import (METADATA_KEY, RGB_PREFIXES, packed_attribute_names, packed_payloads,
                                read_packed_words, rgb_packed_attribute_names, transfer_attribute_names,
                                write_bakes)
from ..scene.light_store import light_rows, resum_light, store_light, store_light_sources, stored_light

HELPER_PREFIX = "_SHPRT_"
#: Blender-side copies of the file's glTF-frame data (SHPRT_GLTF_T0.., SHPRT_GLTF_Q0.., SHPRT_GLTF_AO).
RECORD_PREFIX = "SHPRT_GLTF_"
#: In the mesh metadata: the file's extras.shprt as JSON text (ID properties hold no None).
RECORD_KEY = "gltf_extras"
#: On the scene: the file's light, {"gltf": JSON text, "blender": the float32 light it was stored as}.
LIGHT_RECORD_KEY = "shprt_gltf_light"
#: Blender (x, y, z) -> glTF (x, z, -y), as the export uses.
BLENDER_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: COLOR_0 is shprt's AO when it equals T0 / AO_NORMALISER (clamped) to float32 rounding.
AO_MATCH = 1e-6


def blender_frame(coefficients_gltf):
    """(n, k) glTF-frame SH coefficients (or (k, 3) light rows, transposed use) turned back to Blender's frame."""
    c = np.asarray(coefficients_gltf, dtype=np.float64)
    bands = bands_from_n_coeffs(c.shape[1])
    return c @ sh_rotation_matrix(BLENDER_TO_GLTF.T, bands).T


def _importer_module(name):
    """A module of the running glTF importer (io_scene_gltf2.<name>), or None."""
    import importlib
    try:
        return importlib.import_module(f"io_scene_gltf2.{name}")
    except ImportError:
        return None


def _decode(gltf, accessor_index):
    binary = _importer_module("io.imp.gltf2_io_binary")
    return np.array(binary.BinaryData.decode_accessor(gltf, accessor_index))


def _vertex_rows(gltf, pymesh):
    """[(primitive index, (m,) int64 glTF vertex indices)]: the Blender vertices the importer makes, in
    its order (each primitive with POSITION: the sorted distinct indices of its points, lines or triangles)."""
    mesh_module = _importer_module("blender.imp.mesh")
    rows = []
    for i, prim in enumerate(pymesh.primitives):
        if "POSITION" not in prim.attributes:
            continue
        if prim.indices is not None:
            indices = _decode(gltf, prim.indices).reshape(-1)
        else:
            indices = np.arange(gltf.data.accessors[prim.attributes["POSITION"]].count)
        mode = 4 if prim.mode is None else prim.mode
        if mode != 4 and mesh_module is not None:
            points, edges, tris = mesh_module.points_edges_tris(mode, indices)
            indices = next(a for a in (points, edges, tris) if a is not None)
        rows.append((i, np.unique(indices).astype(np.int64)))
    return rows


def _is_shprt_ao(colour, transfer0):
    """Whether (n, 3|4) COLOR_0 values are shprt's AO of (n,) T0."""
    ao = np.clip(np.asarray(transfer0, dtype=np.float64) / AO_NORMALISER, 0.0, 1.0)
    return colour.dtype.kind == 'f' and np.allclose(colour[:, :3], ao[:, None], atol=AO_MATCH, rtol=0)


def _words(codes):
    """{SHPRT_GLTF_Q<j>: (n,) int32} of (n, bytes) uint8 codes (the layout of the bake's SHPRT_Q)."""
    return {RECORD_PREFIX + name[len("SHPRT_"):]: words for name, words in packed_payloads(codes).items()}


def read_record(mesh, metadata):
    """The file's own glTF-frame data kept on an imported mesh, or None when it has none (or it is
    incomplete): (transfer (n, k) float64, codes (n, bytes) uint8 or None, ao (n, 4) or None, extras dict)."""
    text = metadata.get(RECORD_KEY)
    if not text:
        return None
    extras = json.loads(text)
    bands = int(extras["bands"])
    names = _record_names(bands)
    if not all(n in mesh.attributes and mesh.attributes[n].data_type == 'FLOAT_VECTOR' for n in names):
        return None
    transfer = np.concatenate([_read_vectors(mesh, n) for n in names], axis=1)[:, :bands * bands]
    transfer = transfer.astype(np.float64)
    codes = None
    if extras.get("bytes_per_vertex"):
        count = int(extras["bytes_per_vertex"])
        word_names = [RECORD_PREFIX + n[len("SHPRT_"):] for n in packed_attribute_names(count)]
        if not all(n in mesh.attributes for n in word_names):
            return None
        words = np.empty((len(mesh.attributes[word_names[0]].data), len(word_names)), dtype=np.int32)
        for j, name in enumerate(word_names):
            mesh.attributes[name].data.foreach_get("value", words[:, j])
        codes = np.ascontiguousarray(words.astype(">i4")).view(np.uint8).reshape(words.shape[0], 4 * len(word_names))[:, :count]
    ao = None
    if RECORD_PREFIX + "AO" in mesh.attributes:
        ao = np.ones((transfer.shape[0], 4), dtype=np.float32)
        ao[:, :3] = _read_vectors(mesh, RECORD_PREFIX + "AO")
    rgb = rgb_codes = None
    if extras.get("rgb_transfer"):
        channels = [_rgb_record_names(bands, prefix) for prefix in RGB_PREFIXES]
        if not all(n in mesh.attributes for names in channels for n in names):
            return None
        rgb = np.stack([np.concatenate([_read_vectors(mesh, n) for n in names], axis=1)[:, :bands * bands]
                        for names in channels], axis=2).astype(np.float64)
    if extras.get("rgb_codes"):
        rgb_codes = {}
        for stream, data in extras["rgb_codes"]["streams"].items():
            names = [RECORD_PREFIX + n[len("SHPRT_"):] for n in rgb_packed_attribute_names(stream, int(data["bytes"]))]
            if not all(n in mesh.attributes for n in names):
                return None
            rgb_codes[stream] = read_packed_words(mesh, names, int(data["bytes"]))
    return transfer, codes, ao, extras, rgb, rgb_codes


def _rgb_record_names(bands, prefix):
    """SHPRT_GLTF_TR0.. (prefix SHPRT_TR, ...): the file's RGB transfer of one channel, laid out as SHPRT_T*."""
    return [RECORD_PREFIX + prefix[len("SHPRT_"):] + n[len("SHPRT_T"):] for n in transfer_attribute_names(bands)]


def _record_names(bands):
    """SHPRT_GLTF_T0.. : FLOAT_VECTOR attributes, coefficients (0, 1, 2), (3, 4, 5), ... as SHPRT_T*."""
    return [RECORD_PREFIX + n[len("SHPRT_"):] for n in transfer_attribute_names(bands)]


def _write_record(mesh, transfer_gltf, codes, ao, rgb_gltf=None, rgb_codes=None):
    """The file's own numbers, as plain (not colour) attributes: colour attributes would become the
    mesh's active and render colour, which exporters write as COLOR_0."""
    n, k = transfer_gltf.shape
    names = _record_names(bands_from_n_coeffs(k))
    padded = np.zeros((n, 3 * len(names)), dtype=np.float32)
    padded[:, :k] = transfer_gltf
    columns = {name: padded[:, 3 * j:3 * j + 3] for j, name in enumerate(names)}
    for c, prefix in enumerate(RGB_PREFIXES if rgb_gltf is not None else ()):
        padded = np.zeros((n, 3 * len(names)), dtype=np.float32)
        padded[:, :k] = rgb_gltf[:, :, c]
        columns.update({name: padded[:, 3 * j:3 * j + 3]
                        for j, name in enumerate(_rgb_record_names(bands_from_n_coeffs(k), prefix))})
    if ao is not None:
        columns[RECORD_PREFIX + "AO"] = ao[:, :3]
    for name, values in columns.items():
        attribute = mesh.attributes.new(name, 'FLOAT_VECTOR', 'POINT')
        attribute.data.foreach_set("vector", np.ascontiguousarray(values, dtype=np.float32).ravel())
    words = dict(_words(codes)) if codes is not None else {}
    for stream, packed in (rgb_codes or {}).items():
        words.update({f"{RECORD_PREFIX}Q{stream}{name[len(RECORD_PREFIX) + 1:]}": w for name, w in _words(packed).items()})
    for name, values in words.items():
        attribute = mesh.attributes.new(name, 'INT', 'POINT')
        attribute.data.foreach_set("value", values)


def _read_vectors(mesh, name):
    attribute = mesh.attributes[name]
    values = np.empty(len(attribute.data) * 3, dtype=np.float32)
    attribute.data.foreach_get("vector", values)
    return values.reshape(-1, 3)


def _blender_codec(transfer, extras, light):
    """The file's codec settings (method, quantizer, budget, objective) designed on Blender-frame transfer,
    as a bake with those settings would: (Codec, codec metadata, codes, decoded, errors)."""
    from .gltf_export import settings_from_codec_data
    settings = settings_from_codec_data(extras)
    codec = settings.design(transfer, light)
    codes = codec.encode(transfer)
    decoded = codec.decode(codes)
    data = codec.as_metadata()
    if settings.method != "auto":
        data["quantizer"] = settings.quantizer
    data["objective"], data["budget"] = settings.objective, settings.budget
    errors = coefficient_errors(transfer, decoded)
    if light is not None:
        errors.update(shaded_errors(transfer, decoded, light))
    finite = {k: float(v) for k, v in errors.items()
              if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)}
    return data, codes, decoded, finite


def _blender_rgb_codec(rgb, extras, light):
    """The file's RGB codec (extras.rgb_codes' name, the direct codec's settings) designed on Blender-frame
    (n, k, 3) RGB transfer, as a bake would: (metadata, {stream: codes}, decoded)."""
    from .gltf_export import settings_from_codec_data
    from ...core.codec.rgb_codecs import design_rgb_codec
    codec = design_rgb_codec(rgb, str(extras["rgb_codes"]["rgb_codec"]), settings_from_codec_data(extras), light)
    codes = codec.encode(rgb)
    return codec.as_metadata(), codes, codec.decode(codes)


class glTF2ImportUserExtension:
    """The importer's entry point for shprt (see the module docstring)."""

    def __init__(self):
        #: id(pymesh) -> {"attributes": [(primitive index, {name: accessor})], "merge": the user's setting}
        self.taken = {}
        #: Blender mesh names imported with shprt data, waiting for their objects' geometry hash.
        self.imported_meshes = []
        #: Blender mesh name -> the file's meshes[i].extras.shprt_light_sources (a mesh's own light).
        self.mesh_lights = {}

    # -- meshes

    def gather_import_mesh_before_hook(self, pymesh, gltf):
        extras = (pymesh.extras or {}).get(METADATA_KEY) if isinstance(pymesh.extras, dict) else None
        if not isinstance(extras, dict):
            return
        taken = []
        for i, prim in enumerate(pymesh.primitives):
            names = [a for a in prim.attributes if a.startswith(HELPER_PREFIX)]
            if "COLOR_0" in prim.attributes and "_SHPRT_T0" in prim.attributes:
                colour = _decode(gltf, prim.attributes["COLOR_0"])
                if _is_shprt_ao(colour, _decode(gltf, prim.attributes["_SHPRT_T0"])[:, 0]):
                    names.append("COLOR_0")
            taken.append((i, {name: prim.attributes.pop(name) for name in names}))
        if not any(attributes for _, attributes in taken):
            return
        self.taken[id(pymesh)] = {"attributes": taken, "merge": gltf.import_settings.get("merge_vertices")}
        if gltf.import_settings.get("merge_vertices"):
            gltf.import_settings["merge_vertices"] = False
            gltf.log.warning(f"shprt: 'Merge Vertices' is off for mesh '{pymesh.name}', so that each vertex "
                             f"keeps its own PRT data")

    def gather_import_mesh_after_hook(self, pymesh, mesh, gltf):
        extras = pymesh.extras if isinstance(pymesh.extras, dict) else {}
        if "shprt_light_sources" in extras:           # --light-centre object: the mesh's own light
            self.mesh_lights[mesh.name] = extras["shprt_light_sources"]
        entry = self.taken.pop(id(pymesh), None)
        if entry is None:
            return
        for i, attributes in entry["attributes"]:          # the parsed glTF as it was
            pymesh.primitives[i].attributes.update(attributes)
        if entry["merge"] is not None:
            gltf.import_settings["merge_vertices"] = entry["merge"]
        try:
            self._import_mesh(pymesh, mesh, gltf, dict(entry["attributes"]))
        except (KeyError, ValueError, TypeError) as error:
            gltf.log.warning(f"shprt: mesh '{pymesh.name}' imported without its PRT data: {error}")

    def _import_mesh(self, pymesh, mesh, gltf, taken):
        extras = pymesh.extras[METADATA_KEY]
        if extras.get("frame") != "gltf":
            raise ValueError(f"its extras.shprt frame is {extras.get('frame')!r}, not 'gltf'")
        bands = int(extras["bands"])
        k = bands * bands
        rows = _vertex_rows(gltf, pymesh)
        if sum(r.size for _, r in rows) != len(mesh.vertices):
            raise ValueError(f"{len(mesh.vertices)} vertices in Blender but {sum(r.size for _, r in rows)} in the file")

        def gathered(name, width, dtype):
            parts = []
            for i, indices in rows:
                accessor = taken.get(i, {}).get(name)
                if accessor is None:
                    raise KeyError(f"primitive {i} has no {name}")
                parts.append(_decode(gltf, accessor)[indices].astype(dtype))
            return np.concatenate(parts)[:, :width] if parts else np.zeros((0, width), dtype)

        columns = [gathered(f"_SHPRT_T{j}", 3, np.float32) for j in range(len(transfer_attribute_names(bands)))]
        transfer_gltf = np.concatenate(columns, axis=1)[:, :k].astype(np.float64)
        if not np.all(np.isfinite(transfer_gltf)):
            raise ValueError("its _SHPRT_T values are not all finite")
        has_ao = all("COLOR_0" in taken.get(i, {}) for i, _ in rows)
        ao = gathered("COLOR_0", 4, np.float32) if has_ao else None
        codes = None
        if extras.get("bytes_per_vertex"):
            count = int(extras["bytes_per_vertex"])
            q = [gathered(f"_SHPRT_Q{j}", 4, np.uint8) for j in range(-(-count // 4))]
            codes = np.concatenate(q, axis=1)[:, :count]
        rgb_gltf = rgb_codes = None
        if extras.get("rgb_transfer"):
            rgb_gltf = np.stack([np.concatenate([gathered(f"_SHPRT_{prefix[len('SHPRT_'):]}{j}", 3, np.float32)
                                                 for j in range(len(transfer_attribute_names(bands)))],
                                                axis=1)[:, :k] for prefix in RGB_PREFIXES], axis=2).astype(np.float64)
            if not np.all(np.isfinite(rgb_gltf)):
                raise ValueError("its _SHPRT_TR/TG/TB values are not all finite")
        if extras.get("rgb_codes") and rgb_gltf is not None:
            rgb_codes = {stream: np.concatenate([gathered(f"_SHPRT_Q{stream}{j}", 4, np.uint8)
                                                 for j in range(-(-int(data["bytes"]) // 4))],
                                                axis=1)[:, :int(data["bytes"])]
                         for stream, data in extras["rgb_codes"]["streams"].items()}
        transfer = blender_frame(transfer_gltf)
        light = stored_light(bpy.context.scene) if hasattr(bpy.context.scene, "shprt") else None
        if light is not None:
            light = light_rows(light, k)
        metadata = {"format": 1, "bands": bands, "domain": 'POINT', "rays": 0, "sampler": "glTF import",
                    # baked_at stays a UTC time (the import's), as the panel and the stale messages read it.
                    "baked_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                    "imported_from": os.path.basename(getattr(gltf, "filename", "") or ""),
                    RECORD_KEY: json.dumps(extras)}
        packed = decoded = None
        if codes is not None:
            metadata["codec"], packed, decoded, metadata["errors"] = _blender_codec(transfer, extras, light)
        rgb = rgb_packed = rgb_decoded = None
        if rgb_gltf is not None:
            rgb = np.stack([blender_frame(rgb_gltf[:, :, c]) for c in range(3)], axis=2)
            metadata["bounces"] = metadata["bounces_done"] = int(extras.get("bounces", 0))
            if rgb_codes is not None and codes is not None:
                metadata["rgb_codec"], rgb_packed, rgb_decoded = _blender_rgb_codec(rgb, extras, light)
        write_bakes([(mesh, 'POINT', transfer, metadata)], [packed], [decoded], [rgb], [rgb_packed], [rgb_decoded])
        _write_record(mesh, transfer_gltf, codes, ao, rgb_gltf, rgb_codes)
        self.imported_meshes.append(mesh.name)

    # -- the scene

    def gather_import_scene_before_hook(self, gltf_scene, blender_scene, gltf):
        light = (gltf_scene.extras or {}).get("shprt_light") if isinstance(gltf_scene.extras, dict) else None
        if light is None or not hasattr(blender_scene, "shprt"):
            return
        if blender_scene.shprt.light_bands:
            gltf.log.warning(f"shprt: scene '{blender_scene.name}' keeps its own stored light, not the file's")
            return
        sources = gltf_scene.extras.get("shprt_light_sources")
        try:
            rows = np.asarray(light, dtype=np.float64)
            blender_light = blender_frame(rows.T).T
            parts = _blender_sources(sources) if sources is not None else []
        except (ValueError, TypeError, KeyError, AttributeError) as error:
            gltf.log.warning(f"shprt: the file's shprt_light was not imported: {error}")
            return
        # The world's part: the file's total minus its enabled sources x factor (docs/INTERFACE.md).
        world = light_rows(blender_light, max([blender_light.shape[0]] + [p["coefficients"].shape[0] for p in parts]))
        for p in parts:
            if p["enabled"]:
                world -= p["factor"] * light_rows(p["coefficients"], world.shape[0])
        try:
            store_light(blender_scene, world, "the glTF file's shprt_light", irradiance_range(world)["min_luminance"])
            store_light_sources(blender_scene, parts)
        except ValueError as error:
            gltf.log.warning(f"shprt: the file's shprt_light was not imported: {error}")
            return
        for p in parts:                              # the file's toggles and factors (one re-sum below)
            item = blender_scene.shprt.light_sources[p["name"]]
            item["enabled"], item["factor"] = p["enabled"], p["factor"]
        resum_light(blender_scene)
        # The file's numbers, for an export of the light unchanged (see the module docstring).
        record = {"gltf": json.dumps(light), "blender": stored_light(blender_scene).ravel().tolist()}
        if sources is not None:
            record.update(sources_gltf=json.dumps(sources), sources_blender=json.dumps(sources_state(blender_scene)))
        blender_scene[LIGHT_RECORD_KEY] = record

    def _restore_mesh_lights(self, blender_scene, gltf):
        """Each imported mesh with its own light gets it back (on its first object)."""
        for obj in blender_scene.objects:
            sources = self.mesh_lights.pop(obj.data.name, None) if obj.type == 'MESH' else None
            if sources is None:
                continue
            try:
                _restore_mesh_light(blender_scene, obj, sources)
            except (ValueError, TypeError, KeyError, AttributeError) as error:
                gltf.log.warning(f"shprt: mesh '{obj.data.name}' imported without its own light: {error}")
        self.mesh_lights = {}

    def gather_import_scene_after_nodes_hook(self, gltf_scene, blender_scene, gltf):
        if LIGHT_RECORD_KEY in blender_scene.keys():
            for key in ("shprt_light", "shprt_light_sources"):
                if key in blender_scene.keys():
                    del blender_scene[key]    # the file's extras as a custom property: the stored light has it
        self._restore_mesh_lights(blender_scene, gltf)
        if not self.imported_meshes:
            return
        from ..scene.bake_inputs import gather_targets
        from ..scene.staleness import bake_fingerprints
        bpy.context.view_layer.update()
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for obj in blender_scene.objects:
            if obj.type != 'MESH' or obj.data.name not in self.imported_meshes:
                continue
            target = gather_targets([obj], depsgraph)[0]
            metadata = obj.data[METADATA_KEY]
            metadata["geometry_hash"] = geometry_hash(target.samples.positions, target.samples.normals)
            # What shadowed the bake is not in the file: the imported bake goes stale when the object
            # itself or the stored light changes (a group of one, scope 'group').
            for key, value in bake_fingerprints([obj], depsgraph, "group", None)[obj.name].items():
                metadata[key] = value
        self.imported_meshes = []


def _restore_mesh_light(scene, obj, sources):
    """A mesh's own light from the file's meshes[i].extras.shprt_light_sources (glTF frame): its
    record (scene/object_lights.py), seen from the object's bounds centre as imported; the
    importer's copies of the extras as custom properties are replaced by it."""
    from ..scene.light_sources import group_bounds_centre, group_points
    from ..scene.object_lights import store_object_light
    parts = _blender_sources(sources)
    points = group_points([obj])
    bounds = (points.min(axis=0), points.max(axis=0)) if len(points) else (np.zeros(3), np.zeros(3))
    centre = group_bounds_centre([obj])
    for key in ("shprt_light", "shprt_light_sources"):
        if key in obj.data.keys():
            del obj.data[key]
    projected = [dict(p, angle_from_distant=float(entry.get("angle_from_distant", 0.0)), centre=centre, bounds=bounds)
                 for p, entry in zip(parts, sources)]
    store_object_light(scene, obj, projected)


def _blender_sources(sources):
    """The file's shprt_light_sources (glTF frame) as store_light_sources' list, Blender frame."""
    if not isinstance(sources, list):
        raise ValueError("shprt_light_sources is not a list")
    parts = []
    for i, entry in enumerate(sources):
        missing = [k for k in ("name", "coefficients") if not isinstance(entry, dict) or k not in entry]
        if missing:                 # (a KeyError would say only "'name'")
            raise ValueError(f"shprt_light_sources[{i}] has no {' and no '.join(missing)}")
        rows = np.asarray(entry["coefficients"], dtype=np.float64)
        if rows.ndim != 2 or rows.shape[1] != 3:
            raise ValueError(f"shprt_light_sources[{i}] is not rows of [r, g, b]")
        parts.append({"name": str(entry["name"]), "type": str(entry.get("type", "")),
                      "coefficients": blender_frame(rows.T).T, "enabled": bool(entry.get("enabled", True)),
                      "factor": float(entry.get("factor", 1.0)), "angle_from_distant": 0.0})
    return parts


def sources_state(scene):
    """The stored sources as stored (float32 values as float64 lists), to tell an unchanged import."""
    from ..scene.light_store import stored_light_sources
    return [[s["name"], s["type"], s["enabled"], s["factor"], s["coefficients"].ravel().tolist()]
            for s in stored_light_sources(scene)]


def recorded_light_sources(scene):
    """The file's shprt_light_sources (as it had them) when the stored sources are still the ones
    imported from it, else None."""
    record = scene.get(LIGHT_RECORD_KEY) if hasattr(scene, "get") else None
    if record is None or "sources_gltf" not in record:
        return None
    if json.loads(record["sources_blender"]) != sources_state(scene):
        return None
    return json.loads(record["sources_gltf"])


def recorded_light(scene, light):
    """The file's glTF-frame light rows when ``light`` (the scene's stored light) is still the one
    imported from it, else None."""
    record = scene.get(LIGHT_RECORD_KEY) if hasattr(scene, "get") else None
    if record is None or light is None:
        return None
    stored = np.asarray(light, dtype=np.float64).ravel()
    if stored.size != len(record["blender"]) or not np.array_equal(stored, np.asarray(record["blender"])):
        return None
    return json.loads(record["gltf"])

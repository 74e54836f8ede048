"""glTF export of shprt's data through the Blender exporter's add-on hooks.

The exporter (io_scene_gltf2) calls ``glTF2ExportUserExtension`` found on each
enabled add-on's module (shprt_addon/__init__.py hands it this class). Nothing here
post-processes files or reimplements the exporter:

- ``pre_export_hook``: for every baked, up-to-date mesh, the transfer is turned into
  glTF's frame (Y up: glTF (x, y, z) = Blender (x, z, -y)) by an SH rotation, and
  put on the mesh as helper attributes the exporter carries per vertex through its
  own vertex splitting: ``_SHPRT_T0..`` (float VEC3), ``_SHPRT_Q0..`` (the packed
  bytes as exact small floats, VEC4) and ``_SHPRT_AO`` (for COLOR_0). The packed codes
  are encoded again in glTF's frame with the mesh's method (the Y-up rotation mixes
  band-2 coefficients, so Blender-frame codes would not decode to glTF-frame
  transfer). A stale bake (the mesh or its object changed since) is left out with a
  warning, and so is a mesh that already has attributes of the helpers' names that
  shprt did not put there (a shprt glb imported into Blender): those are the user's.
  Warnings go to the exporter's log as popups, so that the export operator reports
  them (Blender's Info editor; 'Warning: ...' on stdout in background mode).
- ``gather_attribute_change``: ``_SHPRT_Q*`` become real UNSIGNED_BYTE VEC4 accessors
  (plain component type 5121, so that 4.2's exporter works too).
- ``gather_mesh_hook``: ``meshes[i].extras.shprt`` gets format, bands, method, frame,
  bits, levels, scale and bias; COLOR_0 becomes the AO (unless turned off, or the
  exporter already wrote one for a material). A baked mesh left out loses the
  Blender-side bake metadata that export_extras would otherwise write as its
  extras.shprt (Blender-frame codec, no matching attributes).
  A mesh with its own light (``--light-centre object``) gets ``extras.shprt_light`` and
  ``extras.shprt_light_sources`` (its total and its sources, glTF's frame; gltf_light_sources.py).
- ``gather_scene_hook``: ``scenes[0].extras.shprt_light``, the light in glTF's frame.
- The helpers are removed once the exporter has gathered everything
  (``gather_gltf_extensions_hook``, after the buffer is built and before the file is
  written, so a failed write leaves none even in background mode, where timers never
  run), again in ``post_export_hook``, in a timer (the UI's safety net for a failure
  while gathering), and at the start of the next export. Only the attributes this
  module added are removed; the user's scene is as it was.
- No SHPRT_* colour attribute becomes a COLOR_n (up to date or stale): 'export all vertex
  colors' off, a render colour of shprt's unset for the export, a material's Base Color read
  from one replaced by the AO (or dropped) in gather_mesh_hook.
- Blender's exporter catches a hook's exception, logs it and writes the file anyway: every hook
  here records the first failure of an export (take_export_failure), which shprt's own entry
  points (the CLI's --gltf, shprt.export_gltf) turn into a failed export with no file.
"""

import functools

import numpy as np

import bpy

from ...core.bands import bands_from_n_coeffs
from ...core.codec.compression import CompressionSettings
from ...core.codec.metrics import coefficient_errors, json_number, shaded_errors
from ...core.codec.rgb_codecs import design_rgb_codec, rgb_shaded_errors
from ...core.sh.rotation import sh_rotation_matrix
from ...core.bake.transfer import AO_NORMALISER
from ..scene.attributes import METADATA_KEY, RGB_PREFIXES, read_rgb_transfer, read_transfer, transfer_attribute_names
from ..scene.light_store import light_rows, stored_light
from .gltf_light_sources import gltf_light_sources, gltf_mesh_light
from ..scene.staleness import stale_reason, texel_stale_reason

#: A texel bake's metadata on the mesh (blender/bake/texel_bake.py), written by gltf_texel_maps.
TEXELS_METADATA_KEY = "shprt_texels"

HELPER_PREFIX = "_SHPRT_"
#: The names of shprt's own colour attributes on a baked mesh (SHPRT_T*, SHPRT_AO, SHPRT_D*, ...).
SHPRT_COLOUR_PREFIX = "SHPRT_"
#: Blender (x, y, z) -> glTF (x, z, -y): the exporter's own Y-up conversion of positions.
BLENDER_TO_GLTF = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
UNSIGNED_BYTE = 5121
FORMAT_VERSION = 1

#: The helper attributes this module put on meshes and has not removed yet:
#: {mesh name: [attribute names]}. Only these are ever removed: an attribute named
#: _SHPRT_* that shprt did not add (an imported shprt glb) belongs to the user.
_helpers_on = {}


#: {mesh name: its render colour attribute's name}, of exported meshes whose render colour was one of
#: shprt's SHPRT_* attributes: unset for the export (the exporter writes a render colour as COLOR_0),
#: put back with the helpers' removal.
_render_colours_unset = {}


def remove_helpers():
    """Remove every helper attribute this module put on any mesh, and give back the render colours the
    export unset (safe to call twice)."""
    for mesh_name, name in _render_colours_unset.items():
        mesh = bpy.data.meshes.get(mesh_name)
        if mesh is not None and name in mesh.color_attributes:
            mesh.color_attributes.default_color_name = name
    _render_colours_unset.clear()
    for mesh_name, names in _helpers_on.items():
        mesh = bpy.data.meshes.get(mesh_name)
        for name in names if mesh is not None else ():
            attribute = mesh.attributes.get(name)
            if attribute is not None:
                mesh.attributes.remove(attribute)
    _helpers_on.clear()


#: One line per mesh of the last export that carried shprt data (what was written, its error).
_last_summary = []


def last_export_summary():
    """Lines describing the PRT data of the last shprt export (for the operator's report)."""
    return list(_last_summary)


def exported_objects(scene, export_settings):
    """The scene's objects the exporter will write, by its own filters (selection, visibility,
    renderability, collection): shprt takes part only in exports that carry a baked mesh."""
    get = export_settings.get
    if get("gltf_collection"):
        collection = bpy.data.collections.get(get("gltf_collection"))
        candidates = list(collection.all_objects) if collection is not None else []
    elif get("gltf_active_collection"):
        collection = bpy.context.collection
        candidates = list(collection.all_objects if get("gltf_active_collection_with_nested") else
                          collection.objects)
    else:
        candidates = list(scene.objects)
    kept = []
    for obj in candidates:
        if get("gltf_selected") and not obj.select_get():
            continue
        if get("gltf_visible") and (not obj.visible_get() or obj.hide_viewport):
            continue
        if get("gltf_renderable") and obj.hide_render:
            continue
        kept.append(obj)
    return kept


def export_summary(mesh_name, extras):
    """One line: what a mesh's PRT data in the file is, and (quantized) the error of its codes."""
    line = f"shprt: mesh '{mesh_name}': {extras['bands']} bands, {extras['method']}"
    errors = extras.get("errors") or {}
    if errors.get("coefficient_psnr") is not None:
        line += f", coefficient PSNR {errors['coefficient_psnr']:.1f} dB as written"
    if errors.get("shaded_rms_percent") is not None:
        line += f", shaded RMS {errors['shaded_rms_percent']:.2f}%"
    rgb = extras.get("rgb_codes")
    if rgb:
        line += f"; RGB transfer {rgb['rgb_codec']} ({rgb['bytes_per_vertex']} bytes)"
        rms = (rgb.get("errors") or {}).get("rgb_shaded_rms_percent")
        if rms is not None:
            line += f", shaded RMS {rms:.2f}% of the mean"
    elif extras.get("rgb_transfer"):
        line += "; RGB transfer float"
    return line


#: The first exception raised inside one of this module's hooks during the current export, as one
#: line, or None. Blender's exporter catches a hook's exception, logs it and writes the file anyway
#: (without the data the hook would have added); shprt's own entry points (the CLI's --gltf, the
#: operator shprt.export_gltf) read this after the export and fail instead of keeping that file.
_hook_failure = None


def take_export_failure():
    """The one-line failure of a hook in the last export (None if every hook ran), cleared."""
    global _hook_failure
    failure, _hook_failure = _hook_failure, None
    return failure


def _recorded(hook):
    """A hook method that records its exception (the first of an export) before the exporter swallows it."""
    @functools.wraps(hook)
    def run(self, *args):
        global _hook_failure
        if hook.__name__ == "pre_export_hook":
            _hook_failure = None                 # a new export
        try:
            return hook(self, *args)
        except Exception as error:
            if _hook_failure is None:
                _hook_failure = f"{error} ({type(error).__name__} in shprt's {hook.__name__})"
            remove_helpers()
            raise
    return run


#: The inputs Blender's exporter reads a material's vertex colour through (its base colour).
BASE_COLOUR_INPUTS = {'BSDF_PRINCIPLED': "Base Color", 'BSDF_DIFFUSE': "Color"}


def _upstream_reads_shprt_colour(socket, seen):
    """Whether a colour attribute node named SHPRT_* feeds ``socket`` (through links and node groups)."""
    for link in socket.links if socket.is_linked else ():
        node = link.from_node
        if node.as_pointer() in seen:
            continue
        seen.add(node.as_pointer())
        name = (node.layer_name if node.type == 'VERTEX_COLOR' else
                node.attribute_name if node.type == 'ATTRIBUTE' and node.attribute_type == 'GEOMETRY' else "")
        if name.startswith(SHPRT_COLOUR_PREFIX):
            return True
        if node.type == 'GROUP' and node.node_tree is not None:
            outputs = [n for n in node.node_tree.nodes if n.type == 'GROUP_OUTPUT']
            if any(_upstream_reads_shprt_colour(i, seen) for n in outputs for i in n.inputs):
                return True
        if any(_upstream_reads_shprt_colour(i, seen) for i in node.inputs):
            return True
    return False


def material_colour_is_shprts(materials):
    """Whether one of ``materials`` (Materials or their names) takes its base colour from an SHPRT_*
    colour attribute: Blender's exporter then writes that attribute (shprt's signed transfer, clamped)
    as the mesh's COLOR_0."""
    for material in materials or ():
        if isinstance(material, str):
            material = bpy.data.materials.get(material)
        tree = getattr(material, "node_tree", None)
        for node in tree.nodes if tree is not None else ():
            name = BASE_COLOUR_INPUTS.get(node.type)
            if name and name in node.inputs and _upstream_reads_shprt_colour(node.inputs[name], set()):
                return True
    return False


def _cleanup_timer():
    remove_helpers()
    return None


def warn(log, message):
    """A warning in the exporter's log that the export operator also reports (popup=True).

    Without popup the message only reaches the console: Blender's glTF exporter
    reports to the user just the log messages marked as popups.
    """
    try:
        log.warning(message, popup=True)
    except TypeError:                          # an exporter whose Log has no popups
        log.warning(message)


def foreign_helper_names(mesh):
    """Attributes named like the helpers (_SHPRT_*) on a mesh that this module did not add."""
    ours = set(_helpers_on.get(mesh.name, ()))
    return [a.name for a in mesh.attributes if a.name.startswith(HELPER_PREFIX) and a.name not in ours]


def _add_helper(mesh, name, data_type, domain, values):
    attribute = mesh.attributes.new(HELPER_PREFIX + name, data_type, domain)
    _helpers_on.setdefault(mesh.name, []).append(attribute.name)
    attribute.data.foreach_set("vector" if data_type == 'FLOAT_VECTOR' else "value",
                               np.ascontiguousarray(values, dtype=np.float32).ravel())


def gltf_frame_transfer(transfer):
    """(e, k) transfer rotated into glTF's frame (the exporter's Y-up turn)."""
    bands = bands_from_n_coeffs(transfer.shape[1])
    return transfer @ sh_rotation_matrix(BLENDER_TO_GLTF, bands).T


def gltf_frame_light(light):
    """(bands**2, 3) light turned into glTF's frame, or None."""
    if light is None:
        return None
    light = np.asarray(light, dtype=np.float64)
    return sh_rotation_matrix(BLENDER_TO_GLTF, bands_from_n_coeffs(light.shape[0])) @ light


def settings_from_codec_data(codec_data):
    """The CompressionSettings a mesh's codec metadata (or a file's extras.shprt) was designed with:
    method, quantizer, the automatic budget and objective (files and bakes from before these were
    kept: mid-rise, 48 bits, 'coefficients')."""
    method = codec_data["method"]
    auto = method.startswith("auto")
    return CompressionSettings("auto" if auto else method, codec_data.get("quantizer") or "midrise",
                               int(method[4:]) if auto else int(codec_data.get("budget", 48)),
                               codec_data.get("objective", "coefficients"))


def export_codec(transfer, codec_data, light):
    """The codec of glTF-frame (n, k) ``transfer``, designed as the bake's was
    (:func:`settings_from_codec_data`), for the 'shading' objective under the light (Blender
    frame, or None) turned into glTF's frame. Returns (Codec, CompressionSettings)."""
    settings = settings_from_codec_data(codec_data)
    frame_light = gltf_frame_light(light)
    design_light = None if frame_light is None else light_rows(frame_light, transfer.shape[1])
    return settings.design(transfer, design_light), settings


def written_errors(transfer, decoded, light):
    """The error figures (core/codec/metrics.py) of the codes in the file against the glTF-frame
    float transfer; the shaded ones under the glTF-frame light when there is one. JSON-ready
    (inf, for exact codes, becomes null)."""
    errors = coefficient_errors(transfer, decoded)
    if light is not None:
        errors.update(shaded_errors(transfer, decoded, light_rows(light, transfer.shape[1])))
    keep = ("coefficient_psnr", "max_abs_error", "shaded_rms_percent", "shaded_max_percent", "shaded_psnr")
    return {k: json_number(errors[k]) for k in keep if k in errors}


def prepare_mesh(mesh, domain, metadata, ao_colour=True, light=None):
    """Put the helper attributes on a mesh; returns its extras dict.

    light : the scene's stored (bands**2, 3) light in Blender's frame, or None: the
    automatic method's 'shading' objective designs with it, and the written codes'
    shaded error is measured under it."""
    from .gltf_import import read_record
    record = read_record(mesh, metadata)
    if record is not None:
        return _prepare_imported(mesh, domain, record, ao_colour)
    bands = int(metadata["bands"])
    transfer = gltf_frame_transfer(read_transfer(mesh, bands))
    _add_transfer_helpers(mesh, domain, transfer)
    if ao_colour:
        ao = np.ones((transfer.shape[0], 4))
        ao[:, :3] = np.clip(transfer[:, :1] / AO_NORMALISER, 0.0, 1.0)   # T_0 is rotation-invariant
        _add_helper(mesh, "AO", 'QUATERNION', domain, ao)
    extras = {"format": FORMAT_VERSION, "bands": bands, "method": "float", "frame": "gltf"}
    if RGB_PREFIXES[0] + "0" in mesh.attributes:
        # Interreflections (issue 14): the total per channel, _SHPRT_TR0.., _SHPRT_TG0.., _SHPRT_TB0..
        # (FLOAT VEC3, laid out as _SHPRT_T*), turned into glTF's frame channel by channel.
        rgb = read_rgb_transfer(mesh, bands)
        for c, prefix in enumerate(RGB_PREFIXES):
            _add_transfer_helpers(mesh, domain, gltf_frame_transfer(rgb[:, :, c]), prefix[len("SHPRT_"):])
        extras["rgb_transfer"] = True
        extras["bounces"] = int(metadata.get("bounces_done", metadata.get("bounces", 0)))
        if metadata.get("codec") and metadata.get("rgb_codec"):
            frame_rgb = np.stack([gltf_frame_transfer(rgb[:, :, c]) for c in range(3)], axis=2)
            extras["rgb_codes"] = _add_rgb_code_helpers(mesh, domain, frame_rgb, metadata, light)
    codec_data = metadata.get("codec")
    if codec_data:
        codec, settings = export_codec(transfer, codec_data, light)
        packed = codec.encode(transfer)
        _add_code_helpers(mesh, domain, packed)
        data = codec.as_metadata()
        extras.update({"method": data["method"], "quantizer": codec_data.get("quantizer"),
                       "bits": data["bits"], "levels": data["levels"], "scale": data["step"],
                       "step": data["step"],            # the same numbers, under the codec's own name
                       "bias": data["bias"], "bytes_per_vertex": codec.bytes_per_vertex,
                       # Per field: 'midrise' or 'midtread' (level = bias + scale * p) or
                       # 'lloyd-max' (levels only; its bias and scale are 0).
                       "quantizers": data["quantizers"],
                       "objective": settings.objective,
                       "errors": written_errors(transfer, codec.decode(packed), gltf_frame_light(light))})
    return extras


def export_rgb_codec(frame_rgb, metadata, light):
    """The RGB codec of glTF-frame (n, k, 3) RGB transfer, designed as the bake's was: its codec name
    (metadata 'rgb_codec') with the direct codec's settings (the channels' methods follow from them,
    core/codec/rgb_codecs.py)."""
    settings = settings_from_codec_data(metadata["codec"])
    frame_light = gltf_frame_light(light)
    design_light = None if frame_light is None else light_rows(frame_light, frame_rgb.shape[1])
    return design_rgb_codec(frame_rgb, str(metadata["rgb_codec"]["rgb_codec"]), settings, design_light), frame_light


def _add_rgb_code_helpers(mesh, domain, frame_rgb, metadata, light):
    """_SHPRT_QR0.. (or _SHPRT_QM0..) for glTF-frame RGB transfer; returns extras.shprt.rgb_codes: the
    codec's layout (RGBCodec.as_metadata) and the written codes' shaded error under the light."""
    codec, frame_light = export_rgb_codec(frame_rgb, metadata, light)
    streams = codec.encode(frame_rgb)
    for stream, packed in streams.items():
        _add_code_helpers(mesh, domain, packed, f"Q{stream}")
    data = codec.as_metadata()
    if frame_light is not None:
        errors = rgb_shaded_errors(frame_rgb, codec.decode(streams), light_rows(frame_light, frame_rgb.shape[1]))
        data["errors"] = {k: json_number(v) for k, v in errors.items()}
    return data


def _add_transfer_helpers(mesh, domain, transfer, name="T"):
    padded = np.zeros((transfer.shape[0], 3 * len(transfer_attribute_names(bands_from_n_coeffs(transfer.shape[1])))))
    padded[:, :transfer.shape[1]] = transfer
    for j in range(padded.shape[1] // 3):
        _add_helper(mesh, f"{name}{j}", 'FLOAT_VECTOR', domain, padded[:, 3 * j:3 * j + 3])


def _add_code_helpers(mesh, domain, packed, name="Q"):
    padded_bytes = np.zeros((packed.shape[0], 4 * (-(-packed.shape[1] // 4))), dtype=np.float32)
    padded_bytes[:, :packed.shape[1]] = packed
    for j in range(padded_bytes.shape[1] // 4):
        _add_helper(mesh, f"{name}{j}", 'QUATERNION', domain, padded_bytes[:, 4 * j:4 * j + 4])


def _prepare_imported(mesh, domain, record, ao_colour):
    """Helpers of a mesh imported from a shprt file and unchanged since (gltf_import.py): the file's
    own glTF-frame numbers, so that the export writes what was imported, bit for bit."""
    transfer, codes, ao, extras = record[:4]
    rgb, rgb_codes = record[4:] if len(record) > 4 else (None, None)
    _add_transfer_helpers(mesh, domain, transfer)
    if rgb is not None:
        for c, prefix in enumerate(RGB_PREFIXES):
            _add_transfer_helpers(mesh, domain, rgb[:, :, c], prefix[len("SHPRT_"):])
    for stream, packed in (rgb_codes or {}).items():
        _add_code_helpers(mesh, domain, packed, f"Q{stream}")
    if ao_colour:
        if ao is None:
            ao = np.ones((transfer.shape[0], 4))
            ao[:, :3] = np.clip(transfer[:, :1] / AO_NORMALISER, 0.0, 1.0)
        _add_helper(mesh, "AO", 'QUATERNION', domain, ao)
    if codes is not None:
        _add_code_helpers(mesh, domain, codes)
    return extras


def _leave_edit_mode():
    """Leave Edit Mode (or another mode) as the exporter does (io_scene_gltf2 export.save), but before this
    hook reads the bakes: in Edit Mode the evaluated mesh holds none of the mesh's arrays, and every bake's
    staleness check would say 'edited or moved'."""
    active = bpy.context.active_object
    if active is not None and active.mode != 'OBJECT':
        try:
            bpy.ops.object.mode_set(mode='OBJECT')
        except RuntimeError:            # (a linked object cannot be put in Object Mode; the exporter goes on too)
            pass


class glTF2ExportUserExtension:
    """The exporter's entry point for shprt (see the module docstring)."""

    def __init__(self):
        self.extras_by_mesh = {}
        self.light = None
        self.light_sources = []
        self.ao_colour = True
        #: Exporter settings this export changed: {key: the user's value}, put back after the export.
        self.changed_settings = {}
        self.texel_maps = {}           # {mesh name: TexelMapExport} (gltf_texel_maps.py)

    @_recorded
    def pre_export_hook(self, export_settings):
        _leave_edit_mode()
        remove_helpers()                         # leftovers of an export that failed
        _last_summary.clear()
        log = export_settings["log"]
        scene = bpy.context.scene
        self.ao_colour = getattr(getattr(scene, "shprt", None), "export_ao_colour", True)
        baked = {}
        from .gltf_texel_maps import damaged_maps, prepare_texel_maps, texel_baked, texel_gltf_refusal
        self.texel_maps = {}
        checked = set()
        for obj in exported_objects(scene, export_settings):
            if obj.type != 'MESH' or obj.data.name in checked or not texel_baked(obj.data):
                continue
            checked.add(obj.data.name)
            refusal = texel_gltf_refusal(obj.data["shprt_texels"]["bands"])
            if refusal:
                # Blender's own export (File > Export) goes on without it; shprt's CLI and operator
                # refuse such a scene before exporting (texel_gltf_refusals).
                warn(log, f"shprt: mesh '{obj.data.name}' exported without PRT data: {refusal}")
                continue
            reason = damaged_maps(obj.data) or texel_stale_reason(obj, bpy.context.evaluated_depsgraph_get())
            if reason:
                warn(log, f"shprt: mesh '{obj.data.name}' exported without PRT data: {reason}; bake it again")
                continue
            self.texel_maps[obj.data.name] = prepare_texel_maps(obj.data, gltf_frame_transfer)
        for obj in exported_objects(scene, export_settings):
            if obj.type == 'MESH' and METADATA_KEY in obj.data and "SHPRT_T0" in obj.data.attributes:
                baked.setdefault(obj.data.name, []).append(obj)
        self._keep_shprt_colours_out(scene, export_settings)
        if not baked:
            if self.texel_maps:
                self._take_light(scene)          # texel maps only: the light still goes with them
            return                               # no vertex bake: the user's settings stay as they are
        depsgraph = bpy.context.evaluated_depsgraph_get()
        bpy.app.timers.register(_cleanup_timer, first_interval=0.0)
        for mesh_name, objects in baked.items():
            mesh = bpy.data.meshes[mesh_name]
            metadata = mesh[METADATA_KEY].to_dict()
            reason = stale_reason(objects[0], metadata, depsgraph)
            if not reason:
                foreign = foreign_helper_names(mesh)
                if foreign:
                    reason = (f"it already has attributes named {', '.join(foreign)} that shprt did not add "
                              f"(from an imported glTF without shprt's import hook?); rename or remove them")
            if reason:
                warn(log, f"shprt: mesh '{mesh_name}' exported without PRT data: {reason}; bake it again")
                continue
            domain = mesh.attributes["SHPRT_T0"].domain
            self.extras_by_mesh[mesh_name] = prepare_mesh(mesh, domain, metadata, self.ao_colour,
                                                          stored_light(scene))
        if not self.extras_by_mesh:
            return                               # every baked mesh was left out: nothing of shprt's to carry
        self._change_setting(export_settings, "gltf_attributes", True,
                             "shprt: turned on 'Attributes' for this export, so that the PRT data is exported")
        self._take_light(scene)
        for mesh_name, extras in self.extras_by_mesh.items():
            _last_summary.append(export_summary(mesh_name, extras))

    def _keep_shprt_colours_out(self, scene, export_settings):
        """No SHPRT_* colour attribute becomes a COLOR_n (docs/INTERFACE.md "glTF": COLOR_0 is the AO
        written from the glTF-frame transfer, and a stale bake has no shprt data in the file at all).

        Blender's exporter writes every colour attribute of a mesh as COLOR_n with 'export all vertex
        colors' (with a material, or without one and 'use active vertex color when no material'), and
        the render colour of a mesh without a material as COLOR_0: shprt's signed transfer, clamped.
        So, when an exported mesh carries SHPRT_* colour attributes (a vertex bake, up to date or stale),
        the first is off for this export and such a mesh's render colour, if it is one of shprt's, is
        unset until the helpers are removed. A colour a material reads by name still exports."""
        meshes = {obj.data for obj in exported_objects(scene, export_settings) if obj.type == 'MESH'}
        carrying = [mesh for mesh in meshes
                    if any(a.name.startswith(SHPRT_COLOUR_PREFIX) for a in mesh.color_attributes)]
        if not carrying:
            return
        self._change_setting(export_settings, "gltf_all_vertex_colors", False,
                             "shprt: 'export all vertex colors' is off for this export, so that shprt's signed "
                             "data is not written again as clamped COLOR_n; colors used by materials still export")
        if str(export_settings.get("gltf_vertex_color_name") or "").startswith(SHPRT_COLOUR_PREFIX):
            self._change_setting(export_settings, "gltf_vertex_color", "MATERIAL",
                                 f"shprt: the vertex color named '{export_settings['gltf_vertex_color_name']}' is "
                                 f"shprt's signed data, not a colour: this export uses the materials' colors")
        for mesh in carrying:
            render = mesh.color_attributes.default_color_name
            if render.startswith(SHPRT_COLOUR_PREFIX):
                _render_colours_unset[mesh.name] = render
                mesh.color_attributes.default_color_name = ""
                bpy.app.timers.register(_cleanup_timer, first_interval=0.0)    # the UI's safety net

    def _take_light(self, scene):
        light = stored_light(scene)
        if light is not None:
            from .gltf_import import recorded_light
            # A light imported from a shprt file and not changed since is written as the file had it.
            self.light = recorded_light(scene, light) or gltf_frame_light(light).tolist()
            self.light_sources = gltf_light_sources(scene, BLENDER_TO_GLTF)   # the parts, glTF's frame

    def _change_setting(self, export_settings, key, value, message):
        """Set one exporter setting for this export (remembering the user's, put back after)."""
        if export_settings.get(key, False) != value:
            self.changed_settings[key] = export_settings.get(key, False)
            export_settings[key] = value
            warn(export_settings["log"], message)

    def _restore_settings(self, export_settings):
        export_settings.update(self.changed_settings)
        self.changed_settings = {}

    @_recorded
    def gather_attribute_change(self, attribute, data, is_normalized, export_settings):
        if attribute.startswith(HELPER_PREFIX + "Q"):
            data["data"] = np.rint(data["data"]).astype(np.uint8)
            data["component_type"] = UNSIGNED_BYTE
            data["normalized"] = False

    @_recorded
    def gather_mesh_hook(self, gltf_mesh, blender_mesh, blender_object, vertex_groups, modifiers,
                         materials, export_settings):
        texel_maps = self._texel_maps_for(blender_mesh)
        if texel_maps is not None:
            from .gltf_texel_maps import bind_texel_maps
            bind_texel_maps(texel_maps)          # the traversal moves the PNGs into the buffer
            gltf_mesh.extras = dict(gltf_mesh.extras or {}, shprt=texel_maps.extras)
            self._own_light(gltf_mesh, blender_mesh)
            return
        extras = self._extras_for(blender_mesh)
        shprt_colour = material_colour_is_shprts(materials)
        if extras is None:
            if shprt_colour:
                for primitive in gltf_mesh.primitives:         # no shprt-derived data without its bake
                    primitive.attributes.pop("COLOR_0", None)
            if gltf_mesh.extras:
                # A mesh whose bake is not in this file (stale, or imported from a texel bake's file,
                # whose maps are not imported): export_extras copied its Blender-side metadata
                # (extras.shprt, shprt_texels, naming maps and textures the file lacks), its own
                # light's Blender-frame record and preview offsets. None of them goes.
                gltf_mesh.extras = {k: v for k, v in gltf_mesh.extras.items()
                                    if k not in (METADATA_KEY, TEXELS_METADATA_KEY)} or None
                self._own_light(gltf_mesh, blender_mesh, write=False)
            return
        gltf_mesh.extras = dict(gltf_mesh.extras or {}, shprt=extras)
        self._own_light(gltf_mesh, blender_mesh)
        for primitive in gltf_mesh.primitives:
            attributes = primitive.attributes
            ao = attributes.pop(HELPER_PREFIX + "AO", None)
            if shprt_colour:
                attributes.pop("COLOR_0", None)   # the material's SHPRT_* colour: the AO takes its place
            if ao is not None and self.ao_colour and "COLOR_0" not in attributes:
                attributes["COLOR_0"] = ao

    def _own_light(self, gltf_mesh, blender_mesh, write=True):
        """``extras.shprt_light`` and ``shprt_light_sources`` of a mesh with its own light, glTF's frame
        (in place of the Blender-frame record and preview offsets that export_extras copies);
        ``write`` False: only those copies removed."""
        from ..scene.object_lights import OBJECT_LIGHT_KEY, OFFSET_PREFIX
        mesh = getattr(blender_mesh, "original", None) or blender_mesh
        own = gltf_mesh_light(bpy.context.scene, mesh, BLENDER_TO_GLTF) if write else None
        extras = {k: v for k, v in (gltf_mesh.extras or {}).items()
                  if k not in (OBJECT_LIGHT_KEY, "shprt_light_sources") and not k.startswith(OFFSET_PREFIX)}
        gltf_mesh.extras = dict(extras, **own) if own else (extras or None)

    def _extras_for(self, blender_mesh):
        # The exporter's evaluated copy (modifiers applied) keeps the original mesh's name.
        # No looser match: 'ball.001' (say, an imported shprt glb) is not 'ball'.
        for name in (blender_mesh.name, getattr(blender_mesh.original, "name", None)):
            if name in self.extras_by_mesh:
                return self.extras_by_mesh[name]
        return None

    def _texel_maps_for(self, blender_mesh):
        for name in (blender_mesh.name, getattr(blender_mesh.original, "name", None)):
            if name in self.texel_maps:
                return self.texel_maps[name]
        return None

    @_recorded
    def gather_scene_hook(self, gltf_scene, blender_scene, export_settings):
        from .gltf_import import LIGHT_RECORD_KEY
        if gltf_scene.extras:
            # export_extras copied the import's record of the file's light (and, without a stored
            # light, the file's shprt_light extras): the light is written below, or not at all.
            gltf_scene.extras = {k: v for k, v in gltf_scene.extras.items()
                                 if k not in (LIGHT_RECORD_KEY, "shprt_light", "shprt_light_sources")} or None
        if self.light is not None:
            gltf_scene.extras = dict(gltf_scene.extras or {}, shprt_light=self.light)
            if self.light_sources:
                gltf_scene.extras["shprt_light_sources"] = self.light_sources

    @_recorded
    def gather_gltf_extensions_hook(self, gltf, export_settings):
        # Everything is gathered and the buffer built: the file has not been written yet.
        remove_helpers()

    @_recorded
    def post_export_hook(self, export_settings):
        remove_helpers()
        self._restore_settings(export_settings)

"""Writing transfer vectors into mesh color attributes, all meshes at once or none.

docs/INTERFACE.md: SHPRT_T0, SHPRT_T1, SHPRT_T2 are FLOAT_COLOR attributes holding the
coefficients (0, 1, 2), (3, 4, 5), (6, 7, 8) in R, G, B with alpha 1 (SHPRT_T3 ...
for 4 and 5 bands), and SHPRT_AO holds T_0 / 0.886227 in R, G and B. The domain is
POINT, or CORNER where normals split (core/bake/trace_points.py).

A bake writes new attributes under temporary names first, for every mesh; only
when all of them are written are the old attributes removed and the new ones
renamed. A failure before that point removes the new ones and leaves every mesh
as it was.
"""

import numpy as np

from ...core.bake.transfer import AO_NORMALISER
from ...core.bands import bands_from_n_coeffs
from .texel_images import TEXELS_METADATA_KEY, clear_texel_bake

ATTRIBUTE_PREFIX = "SHPRT_"
STAGING_PREFIX = "SHPRT_staging_"
AO_NAME = "SHPRT_AO"
METADATA_KEY = "shprt"



def transfer_attribute_names(bands):
    """['SHPRT_T0', ...]: ceil(bands**2 / 3) names."""
    return [f"{ATTRIBUTE_PREFIX}T{j}" for j in range(-(-bands * bands // 3))]


def owned_attribute_names(mesh):
    """Names of this add-on's attributes on a mesh (everything starting SHPRT_)."""
    return [a.name for a in mesh.attributes if a.name.startswith(ATTRIBUTE_PREFIX)]


def attribute_payloads(per_element, prefix="SHPRT_T", with_ao=True):
    """{name: (e, 4) float32 RGBA} for (e, bands**2) transfer: the T attributes and AO.

    With ``prefix`` 'SHPRT_D' and no AO: the decoded transfer of a quantized method,
    which the preview material shows beside the float one.
    """
    e, count = per_element.shape
    bands = bands_from_n_coeffs(count)
    padded = np.zeros((e, 3 * len(transfer_attribute_names(bands))), dtype=np.float64)
    padded[:, :count] = per_element
    payloads = {}
    for j, name in enumerate(transfer_attribute_names(bands)):
        rgba = np.ones((e, 4), dtype=np.float32)
        rgba[:, :3] = padded[:, 3 * j:3 * j + 3]
        payloads[prefix + name[len("SHPRT_T"):]] = rgba
    if not with_ao:
        return payloads
    ao = np.ones((e, 4), dtype=np.float32)
    ao[:, :3] = (per_element[:, 0] / AO_NORMALISER)[:, None]
    payloads[AO_NAME] = ao
    return payloads


def read_transfer(mesh, bands, prefix="SHPRT_T"):
    """(e, bands**2) float64 transfer read back from a mesh's attributes (the inverse of
    :func:`attribute_payloads`; prefix 'SHPRT_D' reads the decoded transfer)."""
    columns = []
    for name in transfer_attribute_names(bands):
        attribute = mesh.attributes[prefix + name[len("SHPRT_T"):]]
        rgba = np.empty(len(attribute.data) * 4, dtype=np.float32)
        attribute.data.foreach_get("color", rgba)
        columns.append(rgba.reshape(-1, 4)[:, :3])
    return np.concatenate(columns, axis=1)[:, :bands * bands].astype(np.float64)


#: The RGB transfer's attribute prefixes, one per channel (docs/INTERFACE.md): SHPRT_TR0..,
#: SHPRT_TG0.., SHPRT_TB0.. laid out as SHPRT_T0.. are.
RGB_PREFIXES = ("SHPRT_TR", "SHPRT_TG", "SHPRT_TB")


def rgb_payloads(per_element_rgb):
    """{name: (e, 4) float32 RGBA} for (e, bands**2, 3) RGB transfer (direct + bounces) per channel."""
    payloads = {}
    for c, prefix in enumerate(RGB_PREFIXES):
        payloads.update(attribute_payloads(np.ascontiguousarray(per_element_rgb[:, :, c]), prefix, with_ao=False))
    return payloads


def read_rgb_transfer(mesh, bands):
    """(e, bands**2, 3) float64 RGB transfer read back from SHPRT_TR.., SHPRT_TG.., SHPRT_TB..."""
    return np.stack([read_transfer(mesh, bands, prefix) for prefix in RGB_PREFIXES], axis=2)


def packed_attribute_names(byte_count):
    """['SHPRT_Q0', ...]: one INT attribute per 4 bytes of packed codes."""
    return [f"{ATTRIBUTE_PREFIX}Q{j}" for j in range(-(-byte_count // 4))]


def packed_payloads(packed):
    """{name: (e,) int32} for (e, bytes) uint8 packed codes.

    Bytes b0..b3 of a vertex are one big-endian 32-bit word (b0 most significant),
    reinterpreted as a signed int: INT attributes survive save and reload exactly,
    where BYTE_COLOR would be sRGB-encoded (docs/NOTES-blender.md). Q1 holds b4..b7 and Q2
    b8 (unused bytes 0), matching glTF's _SHPRT_Q0..Q2 (docs/INTERFACE.md).
    """
    packed = np.asarray(packed, dtype=np.uint8)
    names = packed_attribute_names(packed.shape[1])
    padded = np.zeros((packed.shape[0], 4 * len(names)), dtype=np.uint8)
    padded[:, :packed.shape[1]] = packed
    words = padded.view(">i4").astype(np.int32)
    return {name: np.ascontiguousarray(words[:, j]) for j, name in enumerate(names)}


#: The decoded RGB transfer of the packed RGB codes, laid out as SHPRT_TR.. (the preview's decoded mode).
DECODED_RGB_PREFIXES = ("SHPRT_DR", "SHPRT_DG", "SHPRT_DB")


def rgb_packed_attribute_names(stream, byte_count):
    """['SHPRT_QR0', ...]: one INT attribute per 4 bytes of one RGB codes stream (R, G, B or M)."""
    return [f"{ATTRIBUTE_PREFIX}Q{stream}{j}" for j in range(-(-byte_count // 4))]


def rgb_packed_payloads(streams):
    """{name: (e,) int32} for {stream: (e, bytes) uint8} RGB codes (core/codec/rgb_codecs.py):
    SHPRT_QR0.., SHPRT_QG0.., SHPRT_QB0.. (3x48, 3x32) or SHPRT_QM0.. (48+565), each word big-endian
    as SHPRT_Q0.. are."""
    payloads = {}
    for stream, packed in streams.items():
        for name, words in packed_payloads(packed).items():
            payloads[f"{ATTRIBUTE_PREFIX}Q{stream}{name[len(ATTRIBUTE_PREFIX) + 1:]}"] = words
    return payloads


def read_packed_words(mesh, names, byte_count):
    """(e, byte_count) uint8 codes from INT attributes ``names`` (the inverse of :func:`packed_payloads`)."""
    words = np.empty((len(mesh.attributes[names[0]].data), len(names)), dtype=np.int32)
    for j, name in enumerate(names):
        mesh.attributes[name].data.foreach_get("value", words[:, j])
    return np.ascontiguousarray(words.astype(">i4")).view(np.uint8).reshape(words.shape[0], 4 * len(names))[:, :byte_count]


def read_rgb_codes(mesh, rgb_metadata):
    """{stream: (e, bytes) uint8} RGB codes read back from a mesh (layout: its metadata's rgb_codec)."""
    return {stream: read_packed_words(mesh, rgb_packed_attribute_names(stream, int(data["bytes"])),
                                      int(data["bytes"]))
            for stream, data in rgb_metadata["streams"].items()}


def read_decoded_rgb_transfer(mesh, bands):
    """(e, bands**2, 3) float64 decoded RGB transfer from SHPRT_DR.., SHPRT_DG.., SHPRT_DB..."""
    return np.stack([read_transfer(mesh, bands, prefix) for prefix in DECODED_RGB_PREFIXES], axis=2)


def _stage(mesh, domain, payloads):
    staged = []
    try:
        for name, values in payloads.items():
            staged_name = STAGING_PREFIX + name[len(ATTRIBUTE_PREFIX):]
            if values.ndim == 2:
                attribute = mesh.color_attributes.new(staged_name, 'FLOAT_COLOR', domain)
            else:
                attribute = mesh.attributes.new(staged_name, 'INT', domain)
            staged.append(attribute.name)
            if len(attribute.data) != values.shape[0]:
                raise ValueError(f"mesh '{mesh.name}': {len(attribute.data)} {domain.lower()}s but "
                                 f"{values.shape[0]} values")
            attribute.data.foreach_set("color" if values.ndim == 2 else "value", values.ravel())
    except Exception:
        _remove(mesh, staged)
        raise
    return staged


def _remove(mesh, names):
    for name in names:
        attribute = mesh.attributes.get(name)
        if attribute is not None:
            mesh.attributes.remove(attribute)


def write_bakes(writes, packed=None, decoded=None, rgb=None, rgb_packed=None, rgb_decoded=None):
    """Write every mesh's attributes and metadata, or none.

    writes : list of (mesh, domain, per_element (e, bands**2) float64, metadata dict).
    packed : optional list (one per write) of (e, bytes) uint8 packed codes, or None.
    decoded : optional list (one per write) of (e, bands**2) decoded transfer, or None.
    rgb : optional list (one per write) of (e, bands**2, 3) RGB transfer with bounces, or None.
    rgb_packed : optional list (one per write) of {stream: (e, bytes) uint8} RGB codes, or None.
    rgb_decoded : optional list (one per write) of (e, bands**2, 3) decoded RGB transfer, or None.
    """
    packed = packed or [None] * len(writes)
    decoded = decoded or [None] * len(writes)
    rgb = rgb or [None] * len(writes)
    rgb_packed = rgb_packed or [None] * len(writes)
    rgb_decoded = rgb_decoded or [None] * len(writes)
    for (mesh, _, values, _), colour in zip(writes, rgb):
        if not np.all(np.isfinite(values)) or (colour is not None and not np.all(np.isfinite(colour))):
            raise FloatingPointError(f"mesh '{mesh.name}': the bake produced NaN or Inf; nothing was written")
    # Blender changes the active and render color when color attributes are added or
    # removed, so both are taken before anything is staged and put back either way.
    chosen = [(mesh.color_attributes.active_color_name, mesh.color_attributes.default_color_name)
              for mesh, _, _, _ in writes]
    staged = []
    try:
        for (mesh, domain, values, _), codes, decoded_values, colour, rgb_codes, rgb_values in zip(
                writes, packed, decoded, rgb, rgb_packed, rgb_decoded):
            payloads = attribute_payloads(values)
            if colour is not None:
                payloads.update(rgb_payloads(colour))
            if rgb_codes is not None:
                payloads.update(rgb_packed_payloads(rgb_codes))
            if rgb_values is not None:
                for c, prefix in enumerate(DECODED_RGB_PREFIXES):
                    payloads.update(attribute_payloads(np.ascontiguousarray(rgb_values[:, :, c]), prefix,
                                                       with_ao=False))
            if codes is not None:
                payloads.update(packed_payloads(codes))
            if decoded_values is not None:
                payloads.update(attribute_payloads(decoded_values, "SHPRT_D", with_ao=False))
            staged.append((mesh, _stage(mesh, domain, payloads)))
    except BaseException:
        for mesh, names in staged:
            _remove(mesh, names)
        for (mesh, _, _, _), (active, default) in zip(writes, chosen):
            _restore_active(mesh, active, default)
        raise
    for (mesh, names), (_, _, _, metadata), (active, default) in zip(staged, writes, chosen):
        _remove(mesh, [n for n in owned_attribute_names(mesh) if not n.startswith(STAGING_PREFIX)])
        for name in names:
            mesh.attributes[name].name = ATTRIBUTE_PREFIX + name[len(STAGING_PREFIX):]
        _restore_active(mesh, active, default)
        mesh[METADATA_KEY] = metadata
        if TEXELS_METADATA_KEY in mesh:
            # The newest bake replaces the other kind (texel_images.py); the caller removes the texel
            # bake's images once repaired objects have their meshes (remove_unnamed_images).
            del mesh[TEXELS_METADATA_KEY]


def _restore_active(mesh, active, default):
    """Keep the user's active and render color attributes where they were before the bake.

    Blender makes the first color attribute added to a mesh with none its active and
    render color; a mesh that had none (or had one of ours that this bake does not
    write again) gets none back, so signed transfer data never becomes the render
    color (which exporters write as COLOR_0) behind the user's back.
    """
    colors = mesh.color_attributes
    colors.active_color_name = active if active and active in colors else ""
    colors.default_color_name = default if default and default in colors else ""


def clear_vertex_bake(mesh):
    """Remove a mesh's vertex bake (this add-on's attributes and their metadata), keeping the user's
    active and render colours; returns how many attributes went."""
    names = owned_attribute_names(mesh)
    if names:
        active, default = mesh.color_attributes.active_color_name, mesh.color_attributes.default_color_name
        _remove(mesh, names)
        _restore_active(mesh, active, default)
    if METADATA_KEY in mesh:
        del mesh[METADATA_KEY]
    return len(names)


def clear_bake(mesh):
    """Remove a mesh's bake of either kind: its attributes and metadata, and a texel bake's metadata and
    the images it named (texel_images.clear_texel_bake). Returns how many attributes went."""
    removed = clear_vertex_bake(mesh)
    clear_texel_bake(mesh)
    return removed

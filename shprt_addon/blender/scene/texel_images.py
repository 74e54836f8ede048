"""Writing texel maps into Blender images, every map of a bake or none.

Float maps (core/texels/maps.py) become float RGBA images, 'Non-Color'; written to a
folder (--save-images) they are OpenEXR files (32-bit float, ZIP, lossless) that the
images then point to, otherwise they are packed into the .blend as OpenEXR. Packed
codes become 8-bit RGBA 'Non-Color' images (PNG when written or packed), so each
byte is stored exactly; sample them with Closest interpolation (no filtering).

Every image is made under a temporary name first; only when all are made (and
written) are the old images of those names removed and the new ones renamed, so a
failure leaves the previous maps as they were.

A mesh holds one bake, of one kind: the newest. When a bake commits (a texel bake here,
commit_texel_bakes; a vertex bake in attributes.write_bakes), it replaces the mesh's
bake of the other kind, and the images its previous texel bake named that the new bake
does not write again are removed (remove_unnamed_images): only those the metadata named
(or the preview decoded from them), never an image that merely shares their prefix, and
none that another mesh's texel bake still names.
"""

import os

import numpy as np

STAGING_SUFFIX = ".shprt_staging"
#: A texel bake's metadata on its mesh (blender/bake/texel_bake.py; docs/INTERFACE.md "Texel maps").
TEXELS_METADATA_KEY = "shprt_texels"


class TexelMap:
    """One image to write: name, pixels (texels, 4) (float32 RGBA, or uint8 for codes), width, height."""

    def __init__(self, name, pixels, width, height):
        self.name, self.pixels, self.width, self.height = name, pixels, width, height
        self.is_float = pixels.dtype != np.uint8


def read_code_bytes(image_names, width, height, byte_count):
    """(width x height, byte_count) uint8 packed codes read back from the 8-bit code images
    ``image_names`` (<object>_SHPRT_Q0..: bytes 4j .. 4j + 3 in R, G, B, A of image j; core/texels/maps.py).
    Blender hands 8-bit pixels over as byte / 255 in float32, so rounding x 255 gives each byte back.
    ValueError naming the image when one is missing or has another size."""
    import bpy
    from ...core.texels.maps import codes_from_packed_maps
    parts = []
    for name in image_names:
        image = bpy.data.images.get(name)
        if image is None:
            raise ValueError(f"its code map '{name}' is missing")
        if tuple(image.size) != (width, height):
            raise ValueError(f"its code map '{name}' is {image.size[0]} x {image.size[1]}, not {width} x {height}")
        pixels = np.empty(width * height * 4, dtype=np.float32)
        image.pixels.foreach_get(pixels)
        np.multiply(pixels, np.float32(255.0), out=pixels)
        np.rint(pixels, out=pixels)
        parts.append(pixels.astype(np.uint8).reshape(-1, 4))
        del pixels
    return codes_from_packed_maps(parts, byte_count)


def check_image_folder(folder):
    """The folder's absolute path, made if needed; ValueError when it cannot be written (checked before a bake)."""
    path = os.path.abspath(folder)
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"--save-images '{folder}' is a file, not a folder")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as error:
        raise ValueError(f"--save-images '{folder}': cannot make the folder: {error.strerror}") from None
    if not os.access(path, os.W_OK):
        raise ValueError(f"--save-images '{folder}': the folder is not writable")
    return path


def _new_image(texel_map):
    import bpy
    image = bpy.data.images.new(texel_map.name + STAGING_SUFFIX, texel_map.width, texel_map.height, alpha=True,
                                float_buffer=texel_map.is_float)
    image.colorspace_settings.name = 'Non-Color'
    image.alpha_mode = 'STRAIGHT'
    # No material uses a map until the preview is assigned: without a fake user, saving the
    # .blend would drop the image (Blender writes no datablock with zero users).
    image.use_fake_user = True
    if texel_map.is_float:
        values = np.ascontiguousarray(texel_map.pixels, dtype=np.float32)
    else:
        # Bytes as byte / 255 (Blender turns them back into the same bytes), in one float32 array:
        # at 4096^2 a second temporary would be 268 MB more at the bake's peak (docs/NOTES-texels.md).
        values = np.empty(texel_map.pixels.shape, dtype=np.float32)
        np.divide(texel_map.pixels, np.float32(255.0), out=values)
    image.pixels.foreach_set(values.ravel())
    del values
    image.update()
    return image


def _store(image, texel_map, folder, file_name):
    image.file_format = 'OPEN_EXR' if texel_map.is_float else 'PNG'
    if texel_map.is_float and hasattr(image, "use_half_precision"):
        image.use_half_precision = False          # full float: the transfer is not rounded to 11 bits
    if folder is None:
        image.pack()
        return None
    path = os.path.join(folder, file_name)
    image.filepath_raw = path
    image.save()
    return path


def _files_used_by_other_images(folder, replaced):
    """File names in ``folder`` that images other than ``replaced`` (the maps this bake writes again) read."""
    import bpy
    if folder is None:
        return set()
    folder = os.path.realpath(folder)
    used = set()
    for image in bpy.data.images:
        if image.name in replaced or not image.filepath or image.packed_file is not None:
            continue
        path = os.path.realpath(bpy.path.abspath(image.filepath))
        if os.path.dirname(path) == folder:
            used.add(os.path.basename(path))
    return used


def write_texel_images(maps, folder=None):
    """Make every TexelMap an image (saved into ``folder``, or packed); all or none. Returns the written paths."""
    import bpy
    from ...core.texels.map_files import map_file_names
    made, paths = [], []
    # Object names may hold "/", "../" or characters a file system refuses: the files are named safely,
    # and uniquely, inside the folder (core/texels/map_files.py); the images keep the maps' names.
    files = map_file_names([m.name for m in maps], [".exr" if m.is_float else ".png" for m in maps],
                           _files_used_by_other_images(folder, {m.name for m in maps}))
    try:
        for texel_map, file_name in zip(maps, files):
            image = _new_image(texel_map)
            made.append(image)
            texel_map.pixels = None          # the image holds them now: free ours before the next is made
            path = _store(image, texel_map, folder, file_name)
            if path is not None:
                paths.append(path)
    except BaseException:
        for image in made:
            bpy.data.images.remove(image)
        for path in paths:
            if os.path.exists(path):
                os.remove(path)
        raise
    for image, texel_map in zip(made, maps):
        old = bpy.data.images.get(texel_map.name)
        if old is not None:
            bpy.data.images.remove(old)
        image.name = texel_map.name
    return paths


def texel_image_names(metadata):
    """Every image a texel bake's metadata (a mesh's shprt_texels, or None) names: its maps, RGB maps and
    RGB code maps, and the decoded maps <object>_SHPRT_D.. the texel preview makes from its code maps."""
    if metadata is None:
        return []
    from ...core.texels.maps import decoded_map_names, rgb_decoded_map_names
    names = [str(n) for n in metadata.get("maps", ())] + [str(n) for n in metadata.get("rgb_maps", ())]
    for stream_names in dict(metadata.get("rgb_code_maps", {})).values():
        names += [str(n) for n in stream_names]
    float_maps = [n for n in names if "_SHPRT_T" in n]
    if float_maps and ("codec" in metadata or "rgb_codec" in metadata):
        prefix, coefficients = float_maps[0].rsplit("_SHPRT_T", 1)[0], int(metadata.get("bands", 3)) ** 2
        if "codec" in metadata:
            names += decoded_map_names(prefix, coefficients)
        if "rgb_codec" in metadata:
            names += [n for channel in rgb_decoded_map_names(prefix, coefficients) for n in channel]
    return names


def previous_texel_images(meshes):
    """The image names the texel bakes of ``meshes`` name now (before a bake replaces them)."""
    return [name for mesh in meshes if mesh is not None for name in texel_image_names(mesh.get(TEXELS_METADATA_KEY))]


def remove_unnamed_images(names):
    """Remove the images among ``names`` that no mesh's texel bake names any more; returns how many went.
    Call once the new bake is committed (its metadata on its meshes): what it wrote again stays."""
    import bpy
    named = set()
    for mesh in bpy.data.meshes:
        named.update(texel_image_names(mesh.get(TEXELS_METADATA_KEY)))
    removed = 0
    for name in dict.fromkeys(names):
        image = bpy.data.images.get(name)
        if image is not None and name not in named:
            bpy.data.images.remove(image)
            removed += 1
    return removed


def clear_texel_bake(mesh):
    """Remove a mesh's texel bake: its metadata, and the images it named that no other mesh's texel bake
    names. Returns how many images went."""
    names = texel_image_names(mesh.get(TEXELS_METADATA_KEY))
    if TEXELS_METADATA_KEY in mesh:
        del mesh[TEXELS_METADATA_KEY]
    return remove_unnamed_images(names)


def commit_texel_bakes(bakes, maps, folder=None):
    """Write every TexelMap (write_texel_images: all or none), then give each mesh its texel bake.

    bakes : list of (mesh, metadata dict): the new shprt_texels of each baked mesh. The texel bake
    replaces the mesh's vertex bake (attributes.clear_vertex_bake) once every map is written; the
    caller removes the previous bake's images left unnamed (remove_unnamed_images) after it gave
    repaired objects their meshes. Returns the written paths."""
    from .attributes import clear_vertex_bake
    paths = write_texel_images(maps, folder)
    for mesh, metadata in bakes:
        clear_vertex_bake(mesh)
        mesh[TEXELS_METADATA_KEY] = metadata
    return paths

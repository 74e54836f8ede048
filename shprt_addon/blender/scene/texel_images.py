"""Writing texel maps into Blender images, every map of a bake or none.

Float maps (core/texels/maps.py) become float RGBA images, 'Non-Color'; written to a
folder (--save-images) they are OpenEXR files (32-bit float, ZIP, lossless) that the
images then point to, otherwise they are packed into the .blend as OpenEXR. Packed
codes become 8-bit RGBA 'Non-Color' images (PNG when written or packed), so each
byte is stored exactly; sample them with Closest interpolation (no filtering).

Every image is made under a temporary name first; only when all are made (and
written) are the old images of those names removed and the new ones renamed, so a
failure leaves the previous maps as they were.
"""

import os

import numpy as np

STAGING_SUFFIX = ".shprt_staging"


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


def _store(image, texel_map, folder):
    image.file_format = 'OPEN_EXR' if texel_map.is_float else 'PNG'
    if texel_map.is_float and hasattr(image, "use_half_precision"):
        image.use_half_precision = False          # full float: the transfer is not rounded to 11 bits
    if folder is None:
        image.pack()
        return None
    path = os.path.join(folder, texel_map.name + (".exr" if texel_map.is_float else ".png"))
    image.filepath_raw = path
    image.save()
    return path


def write_texel_images(maps, folder=None):
    """Make every TexelMap an image (saved into ``folder``, or packed); all or none. Returns the written paths."""
    import bpy
    made, paths = [], []
    try:
        for texel_map in maps:
            image = _new_image(texel_map)
            made.append(image)
            texel_map.pixels = None          # the image holds them now: free ours before the next is made
            path = _store(image, texel_map, folder)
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

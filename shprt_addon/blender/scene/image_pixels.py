"""Reading a Blender image as linear float radiance, with clear errors."""

import os

import bpy
import numpy as np

from ...core.colour import srgb_to_linear

#: Colour spaces whose pixels are already scene-linear Rec.709 (Blender's default
#: working space), so they need no conversion.
LINEAR_SPACES = {"Linear Rec.709", "Linear", "Non-Color", "Raw", "Working Space"}


class ImageReadError(ValueError):
    """An image cannot be read (missing file, no pixels, unsupported source)."""


class ImageNeedsRender(Exception):
    """The image's colour space needs OpenColorIO: project the world by rendering it."""


def working_space():
    """Name of the blend file's working colour space ('Linear Rec.709' before 5.0)."""
    colorspace = getattr(bpy.data, "colorspace", None)
    return getattr(colorspace, "working_space", "Linear Rec.709") or "Linear Rec.709"


def load_image_file(path):
    """Load an image file into bpy.data (check_existing), or raise ImageReadError naming it."""
    absolute = bpy.path.abspath(path)
    if os.path.isdir(absolute):
        raise ImageReadError(f"image file '{path}' is a folder, not an image")
    if not os.path.isfile(absolute):
        raise ImageReadError(f"image file '{path}' not found")
    try:
        return bpy.data.images.load(absolute, check_existing=True)
    except RuntimeError as error:
        raise ImageReadError(f"image file '{path}' cannot be read: {str(error).strip()}") from None


def read_image_pixels(image):
    """Linear float pixels of a Blender image.

    Returns
    -------
    pixels : (height, width, channels) float32, row 0 at the bottom, linear.
    notes : list of str, the repairs made (e.g. an 8-bit sRGB image decoded).
    Raises ImageReadError when the image has no pixels (missing or unreadable file,
    movie or tiled sources), ImageNeedsRender for the colour spaces of 8-bit images
    that only OpenColorIO can convert (float images are always read linear).
    """
    label = f"image '{image.name}'"
    if image.source not in {"FILE", "GENERATED"}:
        raise ImageReadError(f"{label}: source {image.source} is not supported; use a single image file")
    if image.source == "FILE" and image.packed_file is None:
        path = bpy.path.abspath(image.filepath, library=image.library)
        if not os.path.isfile(path):
            raise ImageReadError(f"{label}: file '{image.filepath}' not found")
    width, height = image.size
    if width == 0 or height == 0:
        raise ImageReadError(f"{label}: no pixels could be loaded from '{image.filepath}'")
    channels = image.channels
    buffer = np.empty(width * height * channels, dtype=np.float32)
    image.pixels.foreach_get(buffer)
    pixels = buffer.reshape(height, width, channels)
    notes = []
    space = image.colorspace_settings.name
    linear_709 = working_space() == "Linear Rec.709"
    if image.is_float:
        # Blender converts a float buffer to the scene-linear working space when it
        # loads it (or when its colour space changes), whatever the tag: a 16-bit PNG or
        # an EXR tagged 'sRGB' already reads linear, and so does 'ACEScg' or 'Filmic
        # sRGB' (each checked equal to what Cycles renders). Decoding again would
        # apply the sRGB curve twice.
        pass
    elif space in LINEAR_SPACES and (linear_709 or space == "Working Space"):
        pass
    elif space == "sRGB" and linear_709:
        pixels[..., :3] = srgb_to_linear(pixels[..., :3])
        notes.append(f"{label}: decoded from sRGB to linear")
    else:
        raise ImageNeedsRender(f"{label}: colour space '{space}' needs OpenColorIO")
    if not image.is_float:
        notes.append(f"{label} is an 8-bit image: its brightest light is clipped at 1.0, "
                     "so the light is too dim and too flat; use an HDR (EXR or HDR) image")
    return pixels, notes

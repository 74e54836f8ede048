"""What a texel bake's maps need in memory, checked before the bake. No bpy use.

A bake of W x H texels keeps, for the whole map, its float maps (RGBA float32: 16 bytes a map
and texel, float_map_count(bands**2) maps, three times more for the RGB maps of a bake with
bounces) while it traces; the rest (the coverage, the codes, the images Blender makes) comes
on top. So the float maps alone are a lower bound on the bake's peak: a map whose float maps
do not fit in the machine's memory cannot be baked, and is refused before any work instead of
failing (or swapping) an hour later.
"""

import os

from .maps import float_map_count

#: Bytes of one RGBA float32 texel.
RGBA_FLOAT_BYTES = 16


def float_map_bytes(width, height, bands, bounces=0):
    """Bytes of a texel bake's float maps (its lower bound in memory): W H x 16 x maps (x 4 with bounces)."""
    maps = float_map_count(int(bands) ** 2) * (4 if bounces > 0 else 1)
    return int(width) * int(height) * RGBA_FLOAT_BYTES * maps


def physical_memory_bytes():
    """The machine's physical memory in bytes, or None where the system does not say."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def memory_refusal(width, height, bands, bounces=0, available=None):
    """One line when the float maps of a W x H bake exceed ``available`` bytes (default: the machine's
    physical memory), or None."""
    available = physical_memory_bytes() if available is None else available
    need = float_map_bytes(width, height, bands, bounces)
    if available is None or need <= available:
        return None
    return (f"texel maps of {width} x {height} need at least {need / 2 ** 30:.1f} GiB for their float maps "
            f"alone, more than this machine's {available / 2 ** 30:.1f} GiB of memory: bake at a smaller "
            f"resolution")

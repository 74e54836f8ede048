"""shprt: bake spherical-harmonics precomputed radiance transfer (PRT) in Blender.

After Ko and Ko, "Practical Spherical Harmonics Based PRT Methods", GDC 2008.

This package is the Blender extension's module (``bl_ext.<repo>.shprt`` once
installed; ``shprt_addon`` in the repository). Importing it does not import bpy, so
the numeric core ``shprt_addon.core`` works without Blender; :func:`register` loads
the Blender layer.
"""

__version__ = "0.1.0"   # kept equal to blender_manifest.toml's version by a test


def register():
    from .blender import registration
    registration.register()


def unregister():
    from .blender import registration
    registration.unregister()

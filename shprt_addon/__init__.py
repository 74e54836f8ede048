"""shprt: bake spherical-harmonics precomputed radiance transfer (PRT) in Blender.

After Ko and Ko, "Practical Spherical Harmonics Based PRT Methods", GDC 2008.

This package is the Blender extension's module (``bl_ext.<repo>.shprt`` once
installed; ``shprt_addon`` in the repository). Importing it does not import bpy, so
the numeric core ``shprt_addon.core`` works without Blender; :func:`register` loads
the Blender layer.
"""

__version__ = "0.1.0"   # kept equal to blender_manifest.toml's version by a test


def __getattr__(name):
    """The glTF exporter and importer look for ``glTF2ExportUserExtension`` and
    ``glTF2ImportUserExtension`` on enabled add-ons' modules; they are loaded only then,
    so importing this package still needs no bpy."""
    if name == "glTF2ExportUserExtension":
        from .blender.export.gltf_export import glTF2ExportUserExtension
        return glTF2ExportUserExtension
    if name == "glTF2ImportUserExtension":
        from .blender.export.gltf_import import glTF2ImportUserExtension
        return glTF2ImportUserExtension
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def register():
    from .blender.ui import registration
    registration.register()


def unregister():
    from .blender.ui import registration
    registration.unregister()

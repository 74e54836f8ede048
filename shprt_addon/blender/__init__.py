"""The Blender layer: reads the scene into arrays, calls the core, writes the results.

Everything here may import bpy; nothing in ``shprt_addon.core`` does.
"""

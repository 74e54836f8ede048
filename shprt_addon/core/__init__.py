"""shprt's numeric core: SH basis, sampling, projection, transfer, quantizers, packing.

No bpy use. Every module here imports numpy and the standard library only, so the
core can be tested, benchmarked and reused outside Blender (a test imports it with
``sys.modules['bpy'] = None``).
"""

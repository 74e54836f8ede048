"""Storing transfer in a few bytes: quantizers, Lloyd-Max, bit packing, the M1-M4 and auto codecs, their error figures and GLSL decoders. No bpy use."""

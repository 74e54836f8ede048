"""Slow, obvious references for the fast paths of the core and the ray back ends. No bpy use.

Each module is named after what it is the reference of (``bit_packing_reference`` for
core/codec/bit_packing.py, ...). Its functions compute the same quantity as a fast path in
the plainest way, to be held against it by a test; ``equirect_reference`` keeps the paper's
approximate texel weight, to measure the exact one against. None of them is used in a bake.
"""

"""Slow, obvious references for the fast paths of the core. No bpy use.

Each function here computes the same quantity as a fast path in ``core`` in the
plainest way, to be held against it by a test; none of them is used in a bake.
"""

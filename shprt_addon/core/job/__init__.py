"""Bake jobs: everything the tracing needs, in one numpy file, and the parts workers send back. No bpy use."""

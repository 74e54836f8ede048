"""Scene input and output: reading the world, images and meshes into arrays, writing attributes and the stored light.

Imports the core only (never the UI, the preview or the export).
"""

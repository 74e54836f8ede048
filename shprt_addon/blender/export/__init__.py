"""glTF export through the Blender exporter's add-on hooks."""

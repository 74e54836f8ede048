"""Tracing bake jobs away from Blender: ranges of a job file traced with numpy and embreex only,
by the ``trace`` command, a farm's command lines, or Dask workers (docs/DISTRIBUTED.md). No bpy use."""

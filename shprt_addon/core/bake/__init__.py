"""Transfer baking: which points to trace, the shadow-ray estimator, triangle geometry and the automatic preset. No bpy use."""

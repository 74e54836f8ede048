"""Ray directions: counter-based random numbers, hemisphere samplers and per-point frames. No bpy use."""

"""Per-texel baking: which texels of a UV map a mesh covers, and how islands grow into their margins. No bpy use."""

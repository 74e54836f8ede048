"""Environment light: equirect and mirror-ball conventions, projection to SH, lookup and preview. No bpy use."""

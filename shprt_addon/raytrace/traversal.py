"""How Embree tests rays against triangles: watertight (the default) or fast. No bpy use.

Embree's scene flag RTC_SCENE_FLAG_ROBUST (embreex's ``EmbreeScene(device, robust=True)``,
its default, and what Cycles sets in src/bvh/embree.cpp) makes it use its watertight
triangle test: a ray that meets the edge or the vertex two triangles share hits one of
them (all but about 1 in 10^5 rays aimed exactly at edges). Without the flag Embree uses the Moeller-Trumbore test, about 1.3x faster on a
bake's rays, which lets a few rays through a shared edge (docs/NOTES-bake.md, "Watertight
or fast traversal", has the measurements). The list is defined once here, for the
command line, the panel and the docs; only the Embree back end reads it (Blender's
BVHTree has no such choice).
"""

#: (name, label, description) of every traversal, the default first.
TRAVERSALS = (
    ("watertight", "Watertight", "Embree's robust mode, as in Cycles: rays aimed exactly at shared edges hit "
                                 "(measured: 2 in 250,000 slip through, against 8% with Fast)"),
    ("fast", "Fast", "About 1.3x faster tracing; a few random rays in ten million pass through a shared edge"),
)
TRAVERSAL_NAMES = tuple(name for name, _, _ in TRAVERSALS)
DEFAULT_TRAVERSAL = TRAVERSAL_NAMES[0]


def check_traversal(name, setting="traversal"):
    """``name`` if it is one of TRAVERSAL_NAMES, else ValueError naming ``setting`` and the choices."""
    if name not in TRAVERSAL_NAMES:
        raise ValueError(f"{setting} must be one of {', '.join(TRAVERSAL_NAMES)}, got {name!r}")
    return name


def is_watertight(name):
    """Whether the traversal ``name`` (checked) asks Embree for its robust, watertight test."""
    return check_traversal(name) == "watertight"

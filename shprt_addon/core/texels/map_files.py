"""File names for texel maps written to a folder (--save-images, the panel's Image Folder). No bpy use.

A map is named after its object (``<object>_SHPRT_T0``), and an object's name may hold anything
Blender allows: "/" or "\\" (which would write into a subfolder, or with "../" outside the folder
the user chose), characters Windows refuses in file names (``<>:"|?*``), control characters, a
leading dot (a hidden file), a trailing dot or space (which Windows drops). Each of those becomes
"_". Two maps whose names then meet (``a/b`` and ``a_b``), also when they differ only in case (one
file on macOS and Windows), get ``-2``, ``-3``, ... before the extension, so no map overwrites
another, of this bake or of an earlier one into the same folder; the image's own name is never
changed, only its file.
"""

import re

#: What cannot stand in a file name on some system shprt runs on: separators, Windows' reserved
#: characters, control characters.
UNSAFE_CHARACTERS = re.compile(r'[\\/<>:"|?*\x00-\x1f]')


def safe_file_stem(name):
    """``name`` with every character a file name cannot hold (UNSAFE_CHARACTERS, a leading dot, a
    trailing dot or space) made "_"; never empty."""
    stem = UNSAFE_CHARACTERS.sub("_", str(name))
    stem = re.sub(r"^\.", "_", stem)
    stem = re.sub(r"[. ]$", "_", stem)
    return stem or "_"


def map_file_names(names, extensions, taken=()):
    """[file name] for maps ``names`` with ``extensions`` (".exr", ".png"), in order: safe stems
    (safe_file_stem), made unique ignoring case by a -2, -3, ... suffix, also against ``taken`` (file
    names in the folder that other images already use: an earlier bake's maps of other objects)."""
    taken, files = {str(name).lower() for name in taken}, []
    for name, extension in zip(names, extensions):
        stem = safe_file_stem(name)
        candidate, number = stem + extension, 1
        while candidate.lower() in taken:
            number += 1
            candidate = f"{stem}-{number}{extension}"
        taken.add(candidate.lower())
        files.append(candidate)
    return files

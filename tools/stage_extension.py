"""Stage the extension's source folder: shprt_addon/'s contents plus the manifest.

Blender's extension builder needs __init__.py beside blender_manifest.toml. Rather
than make the repository root a Python package, this copies the add-on package and
the manifest into one folder (default build/extension) that Blender's
``blender_ext.py validate`` and ``build`` read. A compiled library of the working tree
(``make native``'s raytrace/native/*.so) is left out: it is for this machine, and
tools/build_extension.py compiles the one the linux-x64 zip carries.

Usage: python tools/stage_extension.py [OUT_DIR]
"""

import os
import shutil
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def stage(out_dir):
    if os.path.isdir(out_dir):
        shutil.rmtree(out_dir)
    shutil.copytree(os.path.join(REPO, "shprt_addon"), out_dir,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.so.tmp"))
    for name in ("blender_manifest.toml", "LICENSE"):
        source = os.path.join(REPO, name)
        if os.path.exists(source):
            shutil.copy2(source, out_dir)
    return out_dir


if __name__ == "__main__":
    print(stage(os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(REPO, "build", "extension"))))

"""shprt_addon.core, shprt_addon.reference and shprt_addon.farm (the workers) import without Blender.

A fresh interpreter sets sys.modules['bpy'] (and mathutils, bmesh, gpu) to None, so
that any ``import bpy`` raises ImportError, then imports every module of the two
packages, found with pkgutil rather than listed, so a new module is covered the day
it is added. The same interpreter checks that the block works: a Blender-layer
module must fail to import there.
"""

import json
import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SCRIPT = r"""
import importlib, json, pkgutil, sys
for name in ("bpy", "mathutils", "bmesh", "gpu"):
    sys.modules[name] = None          # 'import bpy' now raises ImportError
imported, failed = [], {}
for package_name in ("shprt_addon.core", "shprt_addon.reference", "shprt_addon.farm"):
    package = importlib.import_module(package_name)
    imported.append(package_name)
    for info in pkgutil.walk_packages(package.__path__, package_name + "."):
        try:
            importlib.import_module(info.name)
            imported.append(info.name)
        except Exception as error:
            failed[info.name] = f"{type(error).__name__}: {error}"
try:
    importlib.import_module("shprt_addon.blender.scene.image_pixels")
    block_works = False
except ImportError:
    block_works = True
leaked = sorted(m for m in ("bpy", "mathutils", "bmesh", "gpu") if sys.modules.get(m) is not None)
print(json.dumps({"imported": imported, "failed": failed, "block_works": block_works, "leaked": leaked}))
"""


def test_every_core_and_reference_module_imports_without_bpy():
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["failed"] == {}, report["failed"]
    assert report["block_works"], "importing the Blender layer should have failed without bpy"
    assert report["leaked"] == []
    # Discovery found the modules (not vacuous): the ones that exist today at least.
    for name in ("shprt_addon.core.sh.basis", "shprt_addon.core.env.projection",
                 "shprt_addon.core.env.equirect", "shprt_addon.core.env.mirror_ball",
                 "shprt_addon.core.sh.rotation", "shprt_addon.core.sh.convolution",
                 "shprt_addon.core.env.lookup",
                 "shprt_addon.reference.env_projection_reference"):
        assert name in report["imported"], name
    on_disk = {f[:-3] for f in os.listdir(os.path.join(REPO, "shprt_addon", "core"))
               if f.endswith(".py") and f != "__init__.py"}
    assert {f"shprt_addon.core.{n}" for n in on_disk} <= set(report["imported"])

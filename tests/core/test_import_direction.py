"""Imports run one way: core <- raytrace <- reference (test oracles, built on the back ends'
interface); core <- raytrace <- farm (workers without Blender) <- blender.scene <- blender.bake, blender.preview
<- blender.export <- cli <- blender.ui (which registers the command line in Blender).

Every module of the package is parsed (not imported, so this needs no bpy) and each of its
imports of another shprt_addon module, relative or absolute, at module level or inside a
function, is resolved to the room it lands in. A module may import its own room and any room
of a lower rank, never a higher one and never a sibling of the same rank. Production code
never imports ``reference`` (it holds test oracles) and ``core`` never imports bpy.
"""

import ast
import os

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGE = "shprt_addon"

#: Rooms in import order; a room may import rooms of a lower rank and itself.
RANKS = {
    "core": 0,
    "raytrace": 1,
    "reference": 1.5,          # may use raytrace/occluder.py, the back ends' interface
    "farm": 1.7,               # tracing job ranges without Blender: core and raytrace only
    "blender.scene": 2,
    "blender.bake": 3,
    "blender.preview": 3,
    "blender.export": 4,
    "cli": 5,
    "blender.ui": 6,
    "blender": 7,              # the Blender layer's own __init__ (a docstring)
    "__main__": 7,
    "": 7,                     # the package's own __init__ (register, the glTF hook)
}

#: Names of the package root that any module may import: constants, not code.
ROOT_CONSTANTS = {"__version__"}

#: Modules that Blender itself provides; the core must import none of them.
BLENDER_MODULES = {"bpy", "mathutils", "bmesh", "gpu", "bpy_extras", "addon_utils"}


def room_of(module):
    """The RANKS key a dotted module name (without the package prefix) belongs to."""
    for room in sorted(RANKS, key=len, reverse=True):
        if room and (module == room or module.startswith(room + ".")):
            return room
    return ""


def package_modules():
    """{dotted module name without the package prefix: path} of every .py file of the package."""
    found = {}
    root = os.path.join(REPO, PACKAGE)
    for folder, _, files in os.walk(root):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                parts = os.path.relpath(path, root)[:-3].split(os.sep)
                if parts[-1] == "__init__":
                    parts = parts[:-1]
                found[".".join(parts)] = path
    return found


def imports_of(module, path):
    """[(imported module without the package prefix or a top-level name, line)] of one file."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    is_package = path.endswith("__init__.py")
    here = module.split(".") if module else []
    base = here if is_package else here[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.name
                found.append((name[len(PACKAGE) + 1:] if name.startswith(PACKAGE + ".") else "!" + name,
                              node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parent = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join(parent + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == PACKAGE:
                target = node.module[len(PACKAGE) + 1:]
            else:
                found.append(("!" + (node.module or ""), node.lineno))
                continue
            if node.module is None:           # from . import a, b: each name may be a submodule
                for alias in node.names:
                    found.append(((target + "." if target else "") + alias.name, node.lineno))
            else:
                found.append((target, node.lineno))
    return found


def test_the_rooms_cover_every_module():
    """Every module sits in a named room (a new folder must be given a rank here)."""
    modules = package_modules()
    assert len(modules) > 40, "the walk found the package's modules"
    unplaced = [m for m in modules if room_of(m) == "" and m != ""]
    assert unplaced == []


def test_no_import_runs_upwards():
    modules = package_modules()
    wrong = []
    for module, path in modules.items():
        own = room_of(module)
        for target, line in imports_of(module, path):
            if target.startswith("!") or target in ROOT_CONSTANTS:
                continue
            other = room_of(target)
            if other == own:
                continue
            if RANKS[other] >= RANKS[own] or (other == "reference" and own != "reference"):
                wrong.append(f"{os.path.relpath(path, REPO)}:{line} ({own}) imports {target} ({other})")
    assert wrong == [], "\n".join(wrong)


def test_the_core_imports_nothing_of_blender():
    modules = package_modules()
    wrong = [f"{os.path.relpath(path, REPO)}:{line} imports {target[1:]}"
             for module, path in modules.items() if room_of(module) == "core"
             for target, line in imports_of(module, path)
             if target.startswith("!") and target[1:].split(".")[0] in BLENDER_MODULES]
    assert wrong == []


@pytest.mark.parametrize("source, expected", [
    ("from ..scene.light_store import LIGHT_ROWS\n", "blender.scene.light_store"),
    ("from ...core.bands import sh_index\n", "core.bands"),
    ("from shprt_addon.blender.ui.properties import X\n", "blender.ui.properties"),
])
def test_the_resolver_finds_relative_and_absolute_imports(tmp_path, source, expected):
    """The check is not vacuous: imports written either way resolve to the module they name."""
    path = tmp_path / "mod.py"
    path.write_text(source)
    assert imports_of("blender.preview.mod", str(path))[0][0] == expected


def test_an_upward_import_is_caught(tmp_path):
    """A scene-layer module importing the UI is reported."""
    path = tmp_path / "light_store.py"
    path.write_text("from ..ui.properties import LIGHT_ROWS\n")
    target = imports_of("blender.scene.light_store", str(path))[0][0]
    assert RANKS[room_of(target)] > RANKS[room_of("blender.scene.light_store")]

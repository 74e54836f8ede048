"""Every test that needs bpy carries the ``blender`` marker, so ``-m "not blender"`` runs without Blender.

Parses every tests/**/test_*.py (no import, no bpy). A test needs bpy when

- its file lives in tests/blender/ (that folder's conftest.py skips everything without bpy), or
  imports, at the top, bpy, bmesh, mathutils, addon_utils, shprt_addon.blender or a helper
  module of the tests that does (then the marker must be the module's ``pytestmark``);
- or the test itself imports one of those, asks for the bpy module by name (find_spec,
  importorskip), takes a fixture of tests/blender/conftest.py (``scene``, ``addon``, ``cli``, ...)
  or calls a function or fixture of its module that does (then ``pytestmark`` or the test's
  own ``@pytest.mark.blender``).
"""

import ast
import os
import textwrap

import pytest

TESTS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDER_TESTS = os.path.join(TESTS, "blender")
#: Modules that exist only inside Blender (or the bpy wheel), and the add-on's layer built on them.
BPY_MODULES = ("bpy", "bmesh", "mathutils", "addon_utils", "bpy_extras", "gpu", "shprt_addon.blender")
#: Functions that, given the string "bpy", reach for the module by name.
MODULE_LOOKUPS = ("find_spec", "importorskip", "import_module", "__import__")


def is_bpy_module(name):
    return any(name == m or name.startswith(m + ".") for m in BPY_MODULES)


def imported_names(node):
    """Module names imported by an Import/ImportFrom node (relative imports are the tests' own helpers)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom) and node.module and not node.level:
        return [node.module]
    return []


def helper_modules(folder):
    """{module name: path} of the non-test modules beside the tests in ``folder`` (bake_scenes, ...)."""
    return {name[:-3]: os.path.join(folder, name) for name in sorted(os.listdir(folder))
            if name.endswith(".py") and not name.startswith("test_") and name != "conftest.py"}


def imports_bpy_at_top(tree, helpers, seen=()):
    """True when importing this module imports bpy: directly or through a helper module's top."""
    for node in tree.body:
        for name in imported_names(node):
            if is_bpy_module(name):
                return True
            if name in helpers and name not in seen:
                with open(helpers[name]) as f:
                    if imports_bpy_at_top(ast.parse(f.read()), helpers, (*seen, name)):
                        return True
    return False


def has_blender_mark(expression):
    """True when the AST ``expression`` contains pytest.mark.blender (alone, called or in a list)."""
    return any(isinstance(n, ast.Attribute) and n.attr == "blender" and isinstance(n.value, ast.Attribute)
               and n.value.attr == "mark" for n in ast.walk(expression))


def module_is_marked(tree):
    return any(isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "pytestmark"
                                                    for t in node.targets) and has_blender_mark(node.value)
               for node in tree.body)


def fixture_names(path):
    """Names of the functions decorated with pytest.fixture in ``path``."""
    with open(path) as f:
        tree = ast.parse(f.read())
    return {node.name for node in tree.body if isinstance(node, ast.FunctionDef)
            and any("fixture" in ast.dump(d) for d in node.decorator_list)}


def bpy_evidence(function, bpy_fixtures):
    """The first reason the function itself needs bpy (an import, a lookup, a fixture), else None."""
    for argument in function.args.args:
        if argument.arg in bpy_fixtures:
            return f"takes the Blender fixture {argument.arg!r}"
    for node in ast.walk(function):
        for name in imported_names(node):
            if is_bpy_module(name):
                return f"imports {name}"
        if isinstance(node, ast.Call) and any(isinstance(a, ast.Constant) and a.value == "bpy" for a in node.args):
            called = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if called in MODULE_LOOKUPS:
                return f"looks up the bpy module with {called}"
    return None


def functions_needing_bpy(tree, bpy_fixtures):
    """{name: reason} of the module-level functions that need bpy, directly or through the module's
    other functions and fixtures (called by name or taken as a fixture argument)."""
    functions = {node.name: node for node in tree.body if isinstance(node, ast.FunctionDef)}
    needing = {name: reason for name, f in functions.items() if (reason := bpy_evidence(f, bpy_fixtures))}
    changed = True
    while changed:
        changed = False
        for name, function in functions.items():
            if name in needing:
                continue
            used = {n.id for n in ast.walk(function) if isinstance(n, ast.Name)} | {a.arg for a in function.args.args}
            for other in sorted(used & set(needing)):
                needing[name] = f"uses {other}, which {needing[other]}"
                changed = True
                break
    return needing


def marker_problems(source, in_blender_folder, helpers, bpy_fixtures):
    """Sentences naming each test (or the module) that needs bpy without the blender marker."""
    tree = ast.parse(source)
    if module_is_marked(tree):
        return []
    if in_blender_folder:
        return ["lives in tests/blender/ (whose conftest.py needs bpy) without pytestmark = pytest.mark.blender"]
    if imports_bpy_at_top(tree, helpers):
        return ["imports bpy at the top (directly or through a helper) without pytestmark = pytest.mark.blender"]
    needing = functions_needing_bpy(tree, bpy_fixtures)
    return [f"{node.name} {needing[node.name]} without @pytest.mark.blender" for node in tree.body
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test") and node.name in needing
            and not any(has_blender_mark(d) for d in node.decorator_list)]


def module_paths():
    found = []
    for folder, _, names in os.walk(TESTS):
        found += [os.path.join(folder, n) for n in sorted(names) if n.startswith("test_") and n.endswith(".py")]
    return sorted(found)


BPY_FIXTURES = fixture_names(os.path.join(BLENDER_TESTS, "conftest.py"))


@pytest.mark.parametrize("path", module_paths(), ids=lambda p: os.path.relpath(p, TESTS))
def test_every_test_that_needs_bpy_is_marked_blender(path):
    folder = os.path.dirname(path)
    with open(path) as f:
        problems = marker_problems(f.read(), folder == BLENDER_TESTS, helper_modules(folder), BPY_FIXTURES)
    assert not problems, f"{os.path.relpath(path, TESTS)}: " + "; ".join(problems)


def test_the_blender_fixtures_are_found():
    """The rule above is only as good as this list: the conftest's bpy fixtures must be in it."""
    assert {"addon", "scene", "cli"} <= BPY_FIXTURES


# --- the checker itself can fail ----------------------------------------------------------------------------

def problems_of(source, in_blender_folder=False, helpers=None):
    return marker_problems(textwrap.dedent(source), in_blender_folder, helpers or {}, {"scene", "addon", "cli"})


@pytest.mark.parametrize("source", [
    "import bpy\n\ndef test_a():\n    pass\n",
    "from mathutils import Matrix\n\ndef test_a():\n    pass\n",
    "from shprt_addon.blender.ui import registration\n\ndef test_a():\n    pass\n",
    "def test_a(scene):\n    pass\n",
    "def test_a():\n    import bmesh\n",
    "import importlib.util\n\ndef test_a():\n    importlib.util.find_spec('bpy')\n",
    "import pytest\n\ndef helper(cli):\n    pass\n\n@pytest.fixture\ndef made(addon):\n    pass\n\n"
    "def test_a(made):\n    pass\n",
    "def folder():\n    import bpy\n\ndef test_a():\n    folder()\n",
])
def test_unmarked_bpy_use_is_found(source):
    assert problems_of(source)


def test_a_helper_module_that_imports_bpy_counts(tmp_path):
    helper = tmp_path / "scenes.py"
    helper.write_text("import bpy\n")
    assert problems_of("from scenes import cube\n\ndef test_a():\n    cube()\n", helpers={"scenes": str(helper)})
    helper.write_text("import numpy\n")
    assert not problems_of("from scenes import cube\n\ndef test_a():\n    cube()\n", helpers={"scenes": str(helper)})


@pytest.mark.parametrize("source", [
    "import pytest\nimport bpy\n\npytestmark = pytest.mark.blender\n\ndef test_a(scene):\n    pass\n",
    "import pytest\n\npytestmark = [pytest.mark.slow, pytest.mark.blender]\n\ndef test_a(scene):\n    pass\n",
    "import pytest\n\n@pytest.mark.blender\ndef test_a(scene):\n    pass\n\ndef test_b():\n    pass\n",
    "import numpy\n\ndef test_a(tmp_path):\n    'no bpy here'\n",
])
def test_marked_or_bpy_free_tests_pass(source):
    assert problems_of(source) == []


def test_everything_in_the_blender_folder_needs_the_module_marker():
    source = "import pytest\n\n@pytest.mark.blender\ndef test_a():\n    pass\n"
    assert problems_of(source, in_blender_folder=True)
    assert problems_of("import pytest\n\npytestmark = pytest.mark.blender\n", in_blender_folder=True) == []

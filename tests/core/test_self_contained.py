"""The repository stands on its own and speaks one vocabulary (no bpy; fast).

- No file of the product, its tests, docs or benchmarks points outside the repository
  (``../shared``, ``shared/notes``, ``shared/data``) or to a path of one machine (``/work/...``):
  a user who downloads shprt has neither.
- README's "What is where" table names every folder of ``shprt_addon/`` that holds Python,
  and nothing that does not exist.
- No user-visible text calls Ko & Ko's paper "the seed" ("Seed" is also a bake setting).

Each check is a function run on the repository and, in a parametrised negative case, on a
small planted example that it must reject, so that none of them can pass vacuously.
"""

import ast
import os
import re

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
THIS_FILE = os.path.abspath(__file__)

#: Where the product, its tests, docs and benchmarks live (paths relative to the root).
SCANNED = ("README.md", "Makefile", "docs", "viewer", "shprt_addon", "tests", "benchmarks", "tools",
           "sample_scenes")
SKIPPED_FOLDERS = {"node_modules", "__pycache__", ".pytest_cache"}
#: Text files; meshes, images, .blend and the like are data, not references.
TEXT_SUFFIXES = (".py", ".md", ".js", ".mjs", ".html", ".json", ".toml", ".txt", ".glsl", ".csv", ".ini",
                 ".cfg", ".sh", ".yml", ".yaml")

OUTSIDE_REFERENCE = re.compile(
    r"\.\./shared\b"                                   # ../shared/...
    r"|\bshared/(notes|data)\b"                        # shared/notes, shared/data
    r"|[\"']shared[\"']\s*,\s*[\"'](notes|data)[\"']"   # os.path.join(..., "shared", "data")
    r"|(?<![\w.~-])/work/")                            # /work/main, cd /work/...

#: "the seed" or "seed's" meaning Ko & Ko's paper; "--seed", "random seed", "the same seed" are fine.
PAPER_AS_SEED = re.compile(r"\bseed's\b|\bthe seed\b", re.IGNORECASE)


# --------------------------------------------------------------------------- the checks

def text_files(root, entries=SCANNED):
    """Paths of the text files under ``root``'s ``entries`` (files or folders)."""
    for entry in entries:
        path = os.path.join(root, entry)
        if os.path.isfile(path):
            yield path
        for folder, subfolders, files in os.walk(path):
            subfolders[:] = [s for s in subfolders if s not in SKIPPED_FOLDERS]
            for name in files:
                if name.endswith(TEXT_SUFFIXES) or name == "Makefile":
                    yield os.path.join(folder, name)


def outside_references(root, entries=SCANNED, allowed=(THIS_FILE,)):
    """['path:line: text', ...] for every line that points outside the repository."""
    found = []
    for path in text_files(root, entries):
        if os.path.abspath(path) in allowed:
            continue
        with open(path, encoding="utf-8", errors="replace") as f:
            for number, line in enumerate(f, 1):
                if OUTSIDE_REFERENCE.search(line):
                    found.append(f"{os.path.relpath(path, root)}:{number}: {line.strip()[:120]}")
    return found


def what_is_where_paths(readme_text):
    """The paths (first column, in backticks) of the README's "What is where" table, '/'-free at the end."""
    section = re.search(r"^## What is where\s*$(.*?)(?=^## |\Z)", readme_text, re.MULTILINE | re.DOTALL)
    assert section, 'README.md has no "## What is where" section'
    paths = re.findall(r"^\|\s*`([^`]+)`\s*\|", section.group(1), re.MULTILINE)
    return [p.rstrip("/") for p in paths]


def python_folders(root, package="shprt_addon"):
    """Folders under ``package`` (itself included) that hold .py files, relative to ``root``."""
    folders = []
    for folder, subfolders, files in os.walk(os.path.join(root, package)):
        subfolders[:] = sorted(s for s in subfolders if s not in SKIPPED_FOLDERS)
        if any(name.endswith(".py") for name in files):
            folders.append(os.path.relpath(folder, root).replace(os.sep, "/"))
    return folders


def table_problems(root, readme_text):
    """What the table misses (Python folders it does not name) and names wrongly (paths that do not exist)."""
    named = what_is_where_paths(readme_text)
    missing = [f"{folder}/ is not in README's What is where" for folder in python_folders(root)
               if folder not in named]
    absent = [f"README's What is where names {path}, which does not exist" for path in named
              if not os.path.exists(os.path.join(root, path))]
    return missing + absent


def _strings_in(node):
    return [n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)]


def user_visible_strings(source, every_string=False):
    """Strings of a Python module a user reads: docstrings, and the ``description``, ``name``, ``help``,
    ``items`` and ``bl_label`` / ``bl_description`` values (or, with ``every_string``, every string)."""
    tree = ast.parse(source)
    if every_string:
        return _strings_in(tree)
    strings = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            docstring = ast.get_docstring(node)
            if docstring:
                strings.append(docstring)
        elif isinstance(node, ast.keyword) and node.arg in {"description", "name", "help", "items"}:
            strings += _strings_in(node.value)
        elif isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id in {"bl_label", "bl_description"}
                                                  for t in node.targets):
            strings += _strings_in(node.value)
    return strings


def paper_as_seed(texts):
    """The texts (a list of (where, text)) that call the paper 'the seed'."""
    return [f"{where}: {PAPER_AS_SEED.search(text).group(0)!r} in {text.strip()[:100]!r}"
            for where, text in texts if PAPER_AS_SEED.search(text)]


def _read(path):
    with open(path, encoding="utf-8") as f:
        return f.read()


def repository_user_texts(root):
    """(where, text) of what a user reads: README, docs, the viewer, the UI's and the CLI's strings."""
    texts = [("README.md", _read(os.path.join(root, "README.md")))]
    for folder, suffixes in (("docs", (".md",)), ("viewer", (".md", ".html", ".js"))):
        for name in sorted(os.listdir(os.path.join(root, folder))):
            if name.endswith(suffixes):
                texts.append((f"{folder}/{name}", _read(os.path.join(root, folder, name))))
    ui = os.path.join(root, "shprt_addon", "blender", "ui")
    for name in sorted(os.listdir(ui)):
        if name.endswith(".py"):
            # Every string of the UI modules: the sampler descriptions, for one, sit in a dict
            # that the property's items are built from.
            texts += [(f"shprt_addon/blender/ui/{name}", s)
                      for s in user_visible_strings(_read(os.path.join(ui, name)), every_string=True)]
    cli = os.path.join(root, "shprt_addon", "cli")
    for name in sorted(os.listdir(cli)):
        if name.endswith(".py"):
            texts += [(f"shprt_addon/cli/{name}", s) for s in user_visible_strings(_read(os.path.join(cli, name)))]
    return texts


# --------------------------------------------------------------------------- on the repository

def test_nothing_points_outside_the_repository():
    """README, docs, viewer, the add-on, tests, benchmarks and tools name no ../shared file and no /work/ path."""
    found = outside_references(REPO)
    assert not found, "references outside the repository:\n" + "\n".join(found)


def test_what_is_where_matches_the_tree():
    """Every folder of shprt_addon/ with Python is in README's table, and every path the table names exists."""
    problems = table_problems(REPO, _read(os.path.join(REPO, "README.md")))
    assert not problems, "\n".join(problems)


def test_no_user_visible_text_calls_the_paper_the_seed():
    """'Ko & Ko' or 'the paper', never 'the seed', in README, docs, the viewer, UI tooltips and CLI help."""
    found = paper_as_seed(repository_user_texts(REPO))
    assert not found, "say Ko & Ko or the paper:\n" + "\n".join(found)


# --------------------------------------------------------------------------- the checks can fail

@pytest.mark.parametrize("line, flagged", [
    ("See ../shared/notes/interface.md for the names.", True),
    ("# reads shared/data/meshes/bunny.obj", True),
    ('DATA = os.path.join(os.path.dirname(REPO), "shared", "data")', True),
    ("cd /work/main && python -m http.server 8000", True),
    ("Serve the repository root (python -m http.server 8000) and open it.", False),
    ("the machine is shared and noisy", False),
    ("benchmarks/data/meshes/armadillo_52k_cgal.off", False),
    ("docs/INTERFACE.md", False),
])
def test_outside_references_are_found(tmp_path, line, flagged):
    """A planted line in a planted docs/ file is reported exactly when it points outside."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "note.md").write_text(f"# A note\n\n{line}\n")
    found = outside_references(str(tmp_path), entries=("docs",), allowed=())
    assert bool(found) == flagged, found
    if flagged:
        assert found[0].startswith(os.path.join("docs", "note.md") + ":3:")


TABLE = """# x

## What is where

| path | what lives there |
|---|---|
| `shprt_addon/` | the package |
| `shprt_addon/core/` | the core |
{extra}
## Next
"""


@pytest.mark.parametrize("extra, complaint", [
    ("", None),
    ("| `shprt_addon/gone/` | a folder that was removed |\n", "names shprt_addon/gone, which does not exist"),
])
@pytest.mark.parametrize("with_new_folder", [False, True])
def test_what_is_where_problems_are_found(tmp_path, extra, complaint, with_new_folder):
    """A folder with Python missing from the table, and a row naming nothing, are both reported."""
    for folder in ["shprt_addon", "shprt_addon/core"] + (["shprt_addon/core/new"] if with_new_folder else []):
        (tmp_path / folder).mkdir(parents=True, exist_ok=True)
        (tmp_path / folder / "__init__.py").write_text("")
    problems = table_problems(str(tmp_path), TABLE.format(extra=extra))
    expected = ([complaint] if complaint else []) + (["shprt_addon/core/new/"] if with_new_folder else [])
    assert len(problems) == len(expected), problems
    for words in expected:
        assert any(words in p for p in problems), (words, problems)


@pytest.mark.parametrize("text, flagged", [
    ("8 bits per coefficient, scale-bias (the seed's Method 1)", True),
    ("SH bands (The Seed's 'order')", True),
    ("as the seed does", True),
    ("storage: float, Ko & Ko's M1 (9 bytes)", False),
    ("Random seed: the same seed gives bit-identical bakes", False),
    ("--seed SEED  random seed (default 0)", False),
    ("several seeds give the spread", False),
])
def test_paper_as_seed_is_found(text, flagged):
    assert bool(paper_as_seed([("planted", text)])) == flagged


@pytest.mark.parametrize("source", [
    'import bpy\nclass P:\n    method: bpy.props.EnumProperty(name="M", description="the seed\'s methods")\n',
    'def f(parser):\n    parser.add_argument("--method", help="storage: the seed\'s M1")\n',
    'class SHPRT_OT_x:\n    """Bake as the seed does"""\n',
    'items = dict(x=1)\nP = EnumProperty(items=[("M1", "M1", "scale-bias (the seed\'s Method 1)")])\n',
])
def test_user_visible_strings_reach_tooltips_help_and_docstrings(source):
    """A planted 'the seed' in a description, a help string, a docstring or enum items is read and caught."""
    assert paper_as_seed([("planted", s) for s in user_visible_strings(source)])

"""The library's layers point one way: a module imports only from its own layer or below.

Read from the source with ``ast`` (top-level and function-level imports alike), so a
crossing fails here before it becomes a circle. Viewing is one floor below the topics: each
topic's figures and videos are its own ``labkit.<topic>.views``, drawn with the primitives of
``labkit.viz``, and nothing but a notebook (or a test) imports them, since they need the ``lab``
extra (matplotlib, mediapy, ipywidgets) that the grader's install has not.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys

import pytest

from labkit.submission import ROOT
from labkit.topics import TOPICS

#: bottom to top; a module's layer is the first prefix that matches its name
LAYERS = (
    ("base", ("labkit.validation", "labkit.submission", "labkit.returns", "labkit.topics")),
    ("robots", ("labkit.robots",)),
    ("geometry", ("labkit.geometry",)),
    (
        "2-D worlds",
        ("labkit.world2d",),
    ),  # planning's and potential fields'; labkit.viz.plot draws them
    ("viewing", ("labkit.viz",)),  # the drawing primitives; a topic's views are in its package
    # the manifest's packages (labkit.topics), but the warm-up's: labkit's public names
    ("topics", tuple(t.package for t in TOPICS if t.package != "labkit")),
    ("package", ("labkit",)),  # labkit/__init__.py: the public names (the worker loads them)
    ("grading", ("labkit.grading",)),
)


def _layer(module: str) -> int:
    for index, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return index
    raise AssertionError(f"{module} is in no layer: add it to LAYERS in {__file__}")


def _modules():
    for path in sorted((ROOT / "labkit").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        yield name, path


def _imports(name: str, path) -> set[str]:
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            if base == "labkit":  # from labkit import submission
                found.update(f"labkit.{a.name}" for a in node.names)
            else:
                found.add(base)
    found.discard(name)
    return {m for m in found if m == "labkit" or m.startswith("labkit.")}


@pytest.mark.parametrize(("name", "path"), list(_modules()), ids=lambda v: str(v))
def test_imports_point_down(name, path):
    here = _layer(name)
    for target in sorted(_imports(name, path)):
        assert _layer(target) <= here, (
            f"{name} ({LAYERS[here][0]}) imports {target} ({LAYERS[_layer(target)][0]}): "
            "a layer may only import from its own layer or below"
        )


def test_the_grader_names_no_topic_class():
    for name, path in _modules():
        if name.startswith("labkit.grading"):
            text = path.read_text()
            for word in ("FrankaArm", "Quadruped", "labkit.planning", "labkit.reactive"):
                assert word not in text, f"{name} names {word}"


def test_import_labkit_loads_no_grader():
    code = "import sys, labkit; print(any(m.startswith('labkit.grading') for m in sys.modules))"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert result.stdout.strip() == "False"


def _private_names(name: str, path) -> set[str]:
    """``X._y`` for each ``from X import _y`` of ``labkit`` (a private module or name)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            if base == "labkit" or base.startswith("labkit."):
                found.update(f"{base}.{a.name}" for a in node.names if a.name.startswith("_"))
    return found


def test_a_private_module_is_imported_only_by_its_own_package():
    """``labkit.x._y`` (a private module, or a private name of a module of ``labkit.x``) is
    ``labkit.x``'s own business: another package reaches what it offers through a public
    module or registry (robots cross to the grader's worker through ``labkit.returns``, not
    through the robots' internals)."""
    for name, path in _modules():
        for target in sorted(_imports(name, path) | _private_names(name, path)):
            parts = target.split(".")
            private = [i for i, part in enumerate(parts) if part.startswith("_")]
            if not private:
                continue
            owner = parts[: private[0]]
            if not ROOT.joinpath(*owner).is_dir():  # a private name of a module: its package's
                owner = owner[:-1]
            package = ".".join(owner)
            assert name == package or name.startswith(package + "."), (
                f"{name} imports {target}, a private part of {package}"
            )


#: what only the ``lab`` extra installs (pyproject.toml): the grader's install has none of them
LAB_ONLY = ("matplotlib", "mediapy", "ipywidgets", "IPython")
TOPIC_PACKAGES = ("labkit.world2d", *dict(LAYERS)["topics"])


def _is_view(name: str) -> bool:
    return "views" in name.split(".")


def test_only_views_import_views():
    """A topic's views are imported by its own views package, never by the rest of labkit
    (``from labkit.rl import views`` included)."""
    for name, path in _modules():
        if _is_view(name):
            continue
        named = set(_imports(name, path))
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                named.update(f"{node.module}.{alias.name}" for alias in node.names)
        views = sorted(m for m in named if m.startswith("labkit.") and _is_view(m))
        assert not views, f"{name} imports {views}: only a notebook imports a topic's views"


#: run in a fresh interpreter: the lab extra's packages cannot be imported, as in the grader's
#: install; import every module given and print what failed and which views were loaded
_WITHOUT_LAB = """
import importlib, json, sys

class NoLabExtra:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (no lab extra)", name=name)

BLOCKED = set(json.loads(sys.argv[1]))
sys.meta_path.insert(0, NoLabExtra())
failed = {}
for name in json.loads(sys.argv[2]):
    try:
        importlib.import_module(name)
    except Exception as error:
        failed[name] = f"{type(error).__name__}: {error}"
views = sorted(m for m in sys.modules if "views" in m.split("."))
print(json.dumps({"failed": failed, "views": views}))
"""


def test_the_topics_import_without_the_lab_extra():
    """``import labkit.<topic>``, and every module of a topic that is not a view, works where
    matplotlib, mediapy, ipywidgets and IPython are missing, and loads none of its views."""
    names = ["labkit"] + [
        name
        for name, _ in _modules()
        if any(name == p or name.startswith(p + ".") for p in TOPIC_PACKAGES) and not _is_view(name)
    ]
    assert set(TOPIC_PACKAGES) <= set(names)
    result = subprocess.run(
        [sys.executable, "-c", _WITHOUT_LAB, json.dumps(LAB_ONLY), json.dumps(names)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    found = json.loads(result.stdout.strip().splitlines()[-1])
    assert found["failed"] == {}, f"without the lab extra: {found['failed']}"
    assert found["views"] == [], f"importing the topics loaded {found['views']}"


#: the longest a library module may be: one concept to a file (split by concept, not in halves)
MAX_LINES = 450
#: modules over the limit, each with why it still is
LONG_MODULES = {
    "labkit/cito/tracking.py": "the quadruped's tracking (gains, leg IK, swing paths, the "
    "controller, posing): to be replaced by a whole-body tracking controller",
}


def test_library_modules_stay_short():
    found = {}
    for _, path in _modules():
        lines = len(path.read_text().splitlines())
        if lines > MAX_LINES:
            found[path.relative_to(ROOT).as_posix()] = lines
    long = sorted(set(found) - set(LONG_MODULES))
    assert not long, f"over {MAX_LINES} lines: {', '.join(f'{p} ({found[p]})' for p in long)}"
    fixed = sorted(set(LONG_MODULES) - set(found))
    assert not fixed, f"no longer over {MAX_LINES} lines, remove from LONG_MODULES: {fixed}"

"""The release: ``exercises/`` is generated from ``solutions/`` and no answer leaves with it."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import tempfile
import textwrap
import types
from pathlib import Path

import pytest

from labkit.grading import release
from labkit.grading.release import ReleaseError, strip_hidden_tests, strip_solutions
from labkit.grading.runner import collect
from labkit.submission import ROOT

SOLUTIONS = sorted(p for p in (ROOT / "solutions").glob("*.py") if not p.name.startswith("_"))


def test_exercises_are_up_to_date():
    stale = release.stale_exercises()
    assert not stale, f"exercises/ is out of date ({', '.join(stale)}): run `labkit release`"


def _signatures(source: str) -> dict[str, tuple[str, str | None]]:
    """Qualified name → (arguments, docstring) of every function and class."""
    found = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = prefix + child.name
                arguments = ast.dump(child.args) if not isinstance(child, ast.ClassDef) else ""
                found[name] = (arguments, ast.get_docstring(child))
                visit(child, name + ".")

    visit(ast.parse(source), "")
    return found


@pytest.mark.parametrize("path", SOLUTIONS, ids=lambda p: p.stem)
def test_stubs_keep_the_interface(path):
    source = path.read_text()
    stub = strip_solutions(source, path.stem)
    assert ast.get_docstring(ast.parse(stub)) == ast.get_docstring(ast.parse(source))
    solution_api, stub_api = _signatures(source), _signatures(stub)
    # functions defined inside solution blocks disappear; everything else is kept as it is
    assert {k: v for k, v in solution_api.items() if k in stub_api} == stub_api
    top_level = [name for name in solution_api if "." not in name]
    assert all(name in stub_api for name in top_level)
    module = types.ModuleType(f"_stub_{path.stem}")
    exec(compile(stub, f"exercises/{path.name}", "exec"), module.__dict__)  # importable
    assert set(getattr(module, "__all__", [])) <= set(vars(module))


def test_stub_of_the_warmup_raises_with_its_hint():
    source = (ROOT / "solutions" / "warmup.py").read_text()
    module = types.ModuleType("_stub_warmup")
    exec(compile(strip_solutions(source, "warmup"), "exercises/warmup.py", "exec"), module.__dict__)
    with pytest.raises(
        NotImplementedError, match=r"^implement panda_fk in exercises/warmup\.py \(hint: "
    ):
        module.panda_fk([0.0] * 7)
    with pytest.raises(
        NotImplementedError, match=r"^implement numerical_jacobian in exercises/warmup\.py$"
    ):
        module.numerical_jacobian(abs, [0.0])


def test_strip_replaces_blocks_at_their_indentation():
    source = textwrap.dedent(
        '''\
        """Doc."""


        def helper(x):
            return 2 * x


        def f(x):
            """Square x."""
            # BEGIN SOLUTION
            y = x * x
            return y
            # END SOLUTION


        class Planner:
            def plan(self, start):
                """Plan."""
                if start:
                    # BEGIN SOLUTION hint: think "breadth first"
                    return [start]
                    # END SOLUTION
                return []
        '''
    )
    stub = strip_solutions(source, "demo")
    assert "x * x" not in stub and "[start]" not in stub
    assert '    raise NotImplementedError("implement f in exercises/demo.py")\n' in stub
    assert (
        "            raise NotImplementedError('implement Planner.plan in exercises/demo.py"
        ' (hint: think "breadth first")\')\n'
    ) in stub
    assert "def helper(x):\n    return 2 * x\n" in stub and '"""Square x."""' in stub
    compile(stub, "demo", "exec")


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("def f():\n    # BEGIN SOLUTION\n    return 1\n", r"line 2: BEGIN SOLUTION without END"),
        ("def f():\n    return 1\n    # END SOLUTION\n", r"line 3: END SOLUTION without BEGIN"),
        (
            "def f():\n    # BEGIN SOLUTION\n    return 1\n  # END SOLUTION\n",
            r"line 4: .*indented differently",
        ),
        (
            "# BEGIN SOLUTION\nx = 1\n# END SOLUTION\n",
            r"line 1: a solution block must be inside a function",
        ),
        ("def f():\n    # BEGIN SOLUTIONS\n    return 1\n", r"line 2: malformed marker"),
        ("from solutions.warmup import panda_fk\n", r"line 1: imports from solutions"),
    ],
)
def test_strip_rejects_malformed_sources(source, message):
    with pytest.raises(ReleaseError, match=message):
        strip_solutions(source, "demo")


def test_strip_hidden_tests():
    source = textwrap.dedent(
        """\
        import pytest


        @pytest.mark.points(1)
        def test_seen():
            pass


        @pytest.mark.points(2)
        @pytest.mark.visibility("hidden")
        def test_secret():
            assert 41 + 1 == 42


        @pytest.mark.visibility("after_due_date")
        class TestLater:
            def test_x(self):
                pass
        """
    )
    text, removed = strip_hidden_tests(source)
    assert removed == ["test_secret", "TestLater"]
    assert "test_seen" in text and "41 + 1" not in text and "TestLater" not in text
    compile(text, "t", "exec")
    module_hidden = 'import pytest\npytestmark = [pytest.mark.visibility("hidden")]\n'
    assert strip_hidden_tests(module_hidden) == (None, ["<module>"])


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("release") / "student"
    leaks = release.write_bundle(out)
    return out, leaks


def test_bundle_holds_no_solution_text(bundle):
    out, leaks = bundle
    assert not leaks, "solution text in the release:\n" + "\n".join(
        f"{x.path}: {x.text}" for x in leaks
    )
    secrets = release.solution_secrets()
    assert len(secrets.lines) >= 3 and len(secrets.pairs) >= 10  # the check is not vacuous ...
    long_line = sorted(secrets.lines)[0]
    first, second = next(p for p in sorted(secrets.pairs) if not set(p) & secrets.lines)
    planted = out / "notebooks" / "planted.py"
    planted.parent.mkdir(exist_ok=True)
    try:  # ... and it finds what it looks for
        planted.write_text(f"x = 1\n    {long_line}\n")
        assert {leak.path for leak in release.find_leaks(out, secrets)} == {"notebooks/planted.py"}
        planted.write_text(f"{first}\n\n{second}\n")
        assert {leak.path for leak in release.find_leaks(out, secrets)} == {"notebooks/planted.py"}
        planted.write_text(
            f"{first}\nunrelated = 0\n{second}\n"
        )  # short lines alone are not a leak
        assert release.find_leaks(out, secrets) == []
    finally:
        planted.unlink()


def test_hints_name_the_idea_not_a_line():
    """No stub's hint quotes its block's code; a hint that does is found (planted)."""
    assert release.hint_leaks() == []
    source = (
        "def f(x):\n"
        "    # BEGIN SOLUTION hint: y = np.cumsum(x, axis=0) then return y\n"
        "    y = np.cumsum(x, axis=0)\n"
        "    return y\n"
        "    # END SOLUTION\n"
        "def g(x, rng):\n"
        "    # BEGIN SOLUTION hint: draw rng.random() first; cKDTree for neighbours\n"
        "    u = rng.random()\n"
        "    return cKDTree(x).query(x, k=u)\n"
        "    # END SOLUTION\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "solutions").mkdir()
        (Path(tmp) / "solutions" / "t.py").write_text(source)
        leaks = release.hint_leaks(Path(tmp))
    assert [(x.path, x.text) for x in leaks] == [
        ("solutions/t.py:2 hint", "np.cumsum(x,axis=0)"),
        ("solutions/t.py:2 hint", "y=np.cumsum(x,axis=0)"),
    ]  # an API named in a hint is not a leak


def test_bundle_layout(bundle):
    out, _ = bundle
    assert not (out / "solutions").exists()
    assert not (out / "tests" / "fixtures" / "submissions").exists()
    assert not (out / "tests" / "test_grading.py").exists()
    assert not (out / "tests" / "test_franka.py").exists()  # it holds the answer to panda_fk
    for name in ("labkit", "models", "exercises", "tests", "pyproject.toml", "conftest.py"):
        assert (out / name).exists(), name
    assert not list(out.rglob("__pycache__"))
    for path in (ROOT / "exercises").glob("*.py"):
        assert (out / "exercises" / path.name).read_text() == path.read_text()
    stamp = json.loads((out / release.RELEASE_STAMP).read_text())
    hidden = [t for t in collect(["warmup"]) if t.visibility != "visible"]
    assert stamp["not_in_bundle"]["warmup"] == {
        "tests": len(hidden),
        "points": sum(t.points for t in hidden),
    }
    graded = (out / "tests" / "graded" / "test_warmup.py").read_text()
    assert all(f"def {t.name}(" not in graded for t in hidden)
    assert all(f"def {t.name}(" in graded for t in collect(["warmup"]) if t.visibility == "visible")


@pytest.mark.long
def test_students_can_check_in_the_bundle(bundle):
    out, _ = bundle
    result = subprocess.run(
        [sys.executable, "-m", "labkit.grading.cli", "check", "warmup"],
        cwd=out,
        env={k: v for k, v in __import__("os").environ.items() if k != "LABKIT_SUBMISSION"},
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 1, result.stdout + result.stderr  # the stubs score nothing
    hidden = [t for t in collect(["warmup"]) if t.visibility != "visible"]
    assert "not implemented: implement panda_fk in exercises/warmup.py" in result.stdout
    assert f"{len(hidden)} more tests" in result.stdout, result.stdout


def test_release_refuses_to_overwrite_other_folders(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ReleaseError, match="not empty"):
        release.write_bundle(tmp_path)
    with pytest.raises(ReleaseError, match="refusing"):
        release.write_bundle(ROOT)
    assert (tmp_path / "notes.txt").read_text() == "mine"


PLANTED = '''\
"""Graded tests with data that only the hidden ones use."""

import numpy as np
import pytest

from labkit.robots.scenes import Box, Sphere
from labkit.planning import Path

SHARED = 3

# a ball near the elbow that only the hidden test knows about
HIDDEN_BALL = Sphere((0.4, 0.1, 0.5), 0.05)
HIDDEN_SCENE = [HIDDEN_BALL, Box((1, 1, 1), (0.1, 0.1, 0.1))]


def _hidden_helper():
    return HIDDEN_SCENE


@pytest.fixture
def hidden_fixture():
    return _hidden_helper()


@pytest.mark.points(1)
@pytest.mark.parametrize("seed", [0, pytest.param(7013, marks=pytest.mark.visibility("hidden")), 1])
def test_visible(seed):
    """visible"""
    assert Path is not None and SHARED == 3 and np.pi


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
def test_hidden(hidden_fixture):
    """hidden"""
    assert hidden_fixture and Sphere
'''


def test_what_only_hidden_tests_use_is_stripped_with_them():
    text, removed = strip_hidden_tests(PLANTED)
    compile(text, "planted", "exec")
    for name in ("HIDDEN_BALL", "HIDDEN_SCENE", "_hidden_helper", "hidden_fixture", "Sphere"):
        assert name not in text, name
        assert name in removed
    assert "Box" not in text and "7013" not in text and "near the elbow" not in text
    for name in ("SHARED = 3", "import numpy as np", "from labkit.planning import Path"):
        assert name in text  # what the visible test uses stays
    assert "[0, 1]" in text


def test_bundle_ships_no_name_that_only_hidden_tests_use(bundle):
    out, _ = bundle
    for path in sorted((ROOT / "tests" / "graded").glob("test_*.py")):
        _, removed = strip_hidden_tests(path.read_text())
        shipped = (out / "tests" / "graded" / path.name).read_text()
        tree = ast.parse(shipped)
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        names |= {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.ClassDef)}
        assert not names & set(removed), (path.name, sorted(names & set(removed)))


def _hidden_data_names() -> set[str]:
    """The names hidden tests give their own data: the keys of the files in hidden_data/ and
    every ``name=`` identifier (``table_wall``; a geom's one-word label like "wall" is too
    common to look for) of a graded test that the release strips with its hidden tests."""
    import numpy as np

    names = set()
    for path in sorted((ROOT / release.HIDDEN_DATA).glob("*.npz")):
        with np.load(path) as data:
            names.update(data.files)
    for path in sorted((ROOT / "tests" / "graded").glob("test_*.py")):
        source = path.read_text()
        text, _ = strip_hidden_tests(source)
        kept = ast.dump(ast.parse(text or ""))
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.keyword) and node.arg == "name":
                value = node.value
                if (
                    isinstance(value, ast.Constant)
                    and "_" in str(value.value)
                    and repr(value.value) not in kept
                ):
                    names.add(value.value)
    return names


def test_bundle_ships_no_data_that_only_hidden_tests_use(bundle):
    """A hidden problem's name (``table_wall``) and its data are nowhere in the release: not in
    the library, its data files, the notebooks nor the visible tests."""
    out, _ = bundle
    assert not (out / release.HIDDEN_DATA).exists()
    names = _hidden_data_names()
    assert "table_wall" in names  # the check is not vacuous
    for path in sorted(p for p in out.rglob("*") if p.is_file()):
        data = path.read_bytes()
        if path.suffix == ".npz":  # keys live in the zip's member names
            import zipfile

            with zipfile.ZipFile(path) as archive:
                data = " ".join(archive.namelist()).encode()
        found = sorted(n for n in names if n.encode() in data)
        assert not found, f"{path.relative_to(out)} holds what only hidden tests use: {found}"


def test_bundle_readme_is_for_students(bundle):
    out, _ = bundle
    readme = (out / "README.md").read_text()
    assert "labkit check warmup" in readme and 'pip install -e ".[lab]"' in readme
    assert "Hidden tests" in readme
    for word in ("solutions/", "Instructors", "labkit release", "autograder.zip"):
        assert word not in readme, word
    for notebook in sorted((out / "notebooks").glob("*.ipynb")):
        assert f"`{notebook.name}`" in readme


def test_bundle_cites_only_what_it_holds(bundle):
    """README and notebooks point at no folder the release does not have."""
    out, _ = bundle
    texts = {"README.md": (out / "README.md").read_text()}
    for notebook in sorted((out / "notebooks").glob("*.ipynb")):
        cells = json.loads(notebook.read_text())["cells"]
        texts[notebook.name] = "\n".join("".join(c["source"]) for c in cells)
    for name, text in texts.items():
        for folder in ("benchmarks/", "docs/", "solutions/", "shared/", "tests/fixtures"):
            assert folder not in text, f"{name} cites {folder}, which the release does not hold"


def _mini_repository(folder):
    """The part of a repository that `labkit release --check` reads."""
    import shutil

    for name in ("solutions", "exercises"):
        shutil.copytree(ROOT / name, folder / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", folder / "pyproject.toml")
    (folder / "labkit").mkdir()
    (folder / "labkit" / "__init__.py").write_text("")
    return folder


def test_release_acts_on_the_repository_it_is_run_in(tmp_path):
    clone = _mini_repository(tmp_path / "clone")
    solution = clone / "solutions" / "warmup.py"
    solution.write_text(solution.read_text() + "\n\nEXTRA = 1\n")  # its exercises are stale now
    command = [
        sys.executable,
        "-c",
        "from labkit.grading.cli import main; raise SystemExit(main())",
    ]
    inside = subprocess.run(
        [*command, "release", "--check"], cwd=clone / "exercises", capture_output=True, text=True
    )
    assert inside.returncode == 1, inside.stdout + inside.stderr
    assert f"repository: {clone}" in inside.stdout and "out of date (warmup.py)" in inside.stdout
    outside = subprocess.run(
        [*command, "release", "--check"], cwd=tmp_path, capture_output=True, text=True
    )
    assert outside.returncode == 2 and "instructors' repository" in outside.stderr

"""The student release bundle, and the names of the release steps in one place.

``exercises/`` is generated from ``solutions/`` by :mod:`labkit.grading.stubs`;
hidden tests and what only they use are stripped by :mod:`labkit.grading.hidden`;
solution text is looked for by :mod:`labkit.grading.leaks`.

:func:`write_bundle` writes what students get: ``labkit/``, ``models/``,
``notebooks/``, ``exercises/``, the visible graded tests (what ``labkit check`` runs; the
library's own tests stay with the instructors),
a student README (:func:`student_readme`, from ``templates/student_README.md``),
``pyproject.toml``, ``conftest.py`` and ``RELEASE.json`` (the
version stamp, with the number of tests the autograder runs that are not in
the bundle) — without :data:`INSTRUCTOR_ONLY` paths and files marked
``# labkit: instructor-only``. :func:`find_leaks` checks that no solution
text (see :class:`Secrets`) survives anywhere in it.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
from pathlib import Path

from labkit.grading.hidden import strip_hidden_tests
from labkit.grading.leaks import Leak, Secrets, find_leaks, hint_leaks, solution_secrets
from labkit.grading.stubs import (
    EXERCISE_HEADER,
    ReleaseError,
    exercise_files,
    stale_exercises,
    strip_solutions,
    write_exercises,
)
from labkit.submission import ROOT
from labkit.topics import TOPICS

__all__ = [
    "EXERCISE_HEADER",
    "HIDDEN_DATA",
    "INSTRUCTOR_ONLY",
    "RELEASE_STAMP",
    "Leak",
    "ReleaseError",
    "Secrets",
    "exercise_files",
    "find_leaks",
    "hint_leaks",
    "solution_secrets",
    "stale_exercises",
    "strip_hidden_tests",
    "strip_solutions",
    "student_readme",
    "write_bundle",
    "write_exercises",
]

#: where the graded tests keep the data only hidden tests use (their problems' warm starts):
#: the Gradescope bundle holds it, the student release never does
HIDDEN_DATA = "tests/graded/hidden_data"
#: paths (relative to the root) that stay with the instructors: they use ``solutions/``, or
#: (tests/test_franka.py) check the model against the published kinematics with what is the
#: answer to ``warmup.panda_fk``, or only hidden tests read them (:data:`HIDDEN_DATA`). A file
#: can also opt out with a line ``# labkit: instructor-only``.
INSTRUCTOR_ONLY = (
    HIDDEN_DATA,
    "tests/fixtures/submissions",
    "tests/test_grading.py",
    "tests/test_isolation.py",
    "tests/test_autograder.py",
    "tests/test_release.py",
    "tests/test_franka.py",
)
INSTRUCTOR_ONLY_MARK = "# labkit: instructor-only"
#: what a bundle holds, relative to the root (missing ones are skipped)
BUNDLE_ITEMS = (
    "labkit",
    "models",
    "notebooks",
    "tests/graded",
    "README.md",
    "pyproject.toml",
    "conftest.py",
    "LICENSE",
)
RELEASE_STAMP = "RELEASE.json"
_IGNORED = shutil.ignore_patterns(
    "__pycache__", "*.pyc", ".ipynb_checkpoints", "*.egg-info", ".pytest_cache"
)


# ----------------------------------------------------------------- bundle
def _git_commit(root: Path) -> str | None:
    try:
        result = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if result.returncode != 0:
        return None
    return result.stdout.strip() or None


def _marked(path: Path) -> bool:
    try:
        return any(line.strip() == INSTRUCTOR_ONLY_MARK for line in path.read_text().splitlines())
    except (OSError, UnicodeDecodeError):
        return False


def _prepare_out(out: Path, root: Path) -> None:
    out = out.resolve()
    protected = {
        root,
        *root.parents,
        *(root / name for name in (*BUNDLE_ITEMS, "solutions", "exercises")),
    }
    if out in protected:
        raise ReleaseError(f"refusing to write a release into {out}")
    if out.exists():
        if not out.is_dir():
            raise ReleaseError(f"{out} exists and is not a folder")
        if any(out.iterdir()):
            if not (out / RELEASE_STAMP).is_file():
                raise ReleaseError(
                    f"{out} is not empty and holds no {RELEASE_STAMP}; choose an empty or new folder"
                )
            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def write_bundle(
    out: Path, root: Path = ROOT, hidden: dict[str, dict[str, float]] | None = None
) -> list[Leak]:
    """Write the student release to ``out`` and return the leaks found in it (none, normally).

    ``hidden`` is, per topic, the number and points of the graded tests that
    are not visible (written to ``RELEASE.json`` so that ``labkit check`` can
    mention them); by default it is counted by collecting the graded tests.
    """
    root = root.resolve()
    out = Path(out)
    exercises = exercise_files(root)
    _prepare_out(out, root)
    for item in BUNDLE_ITEMS:
        source = root / item
        if source.is_dir():
            shutil.copytree(source, out / item, ignore=_IGNORED)
        elif source.is_file():
            shutil.copy2(source, out / item)
    for relative in INSTRUCTOR_ONLY:
        target = out / relative
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
        for parent in target.parents:  # no empty folders left behind (tests/fixtures/)
            if parent == out or not parent.is_dir() or any(parent.iterdir()):
                break
            parent.rmdir()
    for path in sorted(out.rglob("*")):
        if (
            path.is_file()
            and path.suffix in (".py", ".md", ".txt", ".xml", ".toml")
            and _marked(path)
        ):
            path.unlink()
    graded = out / "tests" / "graded"
    for path in sorted(graded.glob("*.py")) if graded.is_dir() else []:
        text, _ = strip_hidden_tests(path.read_text(), str(path))
        if text is None:
            path.unlink()
        else:
            path.write_text(text)
    (out / "exercises").mkdir()
    for name, text in exercises.items():
        (out / "exercises" / name).write_text(text)
    if hidden is None:
        from labkit.grading.runner import collect, graded_topics

        hidden = {}
        for test in collect(graded_topics(root), root=root):
            if test.visibility != "visible":
                entry = hidden.setdefault(test.topic, {"tests": 0, "points": 0.0})
                entry["tests"] += 1
                entry["points"] += test.points
    stamp = {
        "format": 1,
        "labkit_version": _version(),
        "source_commit": _git_commit(root),
        "topics": sorted(name[:-3] for name in exercises if not name.startswith("_")),
        "not_in_bundle": hidden,
        "exercises_sha256": {
            name: hashlib.sha256(text.encode()).hexdigest()
            for name, text in sorted(exercises.items())
        },
    }
    (out / RELEASE_STAMP).write_text(json.dumps(stamp, indent=2) + "\n")
    (out / "README.md").write_text(student_readme(out, stamp["topics"]))
    return find_leaks(out, solution_secrets(root)) + hint_leaks(root)


def _notebook_title(path: Path) -> str:
    """The first heading of a notebook's first markdown cell (or its file name)."""
    try:
        cells = json.loads(path.read_text()).get("cells", [])
    except (OSError, ValueError, AttributeError):
        return path.stem
    for cell in cells:
        if cell.get("cell_type") == "markdown":
            for line in "".join(cell.get("source", [])).splitlines():
                if line.startswith("#"):
                    return line.lstrip("#").strip()
    return path.stem


def student_readme(bundle: Path, topics: list[str]) -> str:
    """The student release's README: set up, the notebooks, implement, check, submit, hidden
    tests — nothing that is not in ``bundle``."""
    template = (Path(__file__).parent / "templates" / "student_README.md").read_text()
    notebooks = "\n".join(
        f"- `{p.name}` — {_notebook_title(p)}"
        for p in sorted((bundle / "notebooks").glob("*.ipynb"))
    )
    order = {entry.name: index for index, entry in enumerate(TOPICS)}
    named = sorted((t for t in topics if t != "__init__"), key=lambda t: (order.get(t, 99), t))
    return template.format(
        notebooks=notebooks or "(none)", topics=", ".join(f"`{t}`" for t in named) or "none"
    )


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("labkit")
    except PackageNotFoundError:
        return "unknown"

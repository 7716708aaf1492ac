"""The Gradescope autograder bundle, in Gradescope's own layout, and what runs inside it.

``labkit autograder --out autograder.zip`` writes a zip that Gradescope unzips
into ``/autograder/source``. At its root:

- ``setup.sh`` — Gradescope runs ``/autograder/source/setup.sh`` once when it
  builds the image: it makes a virtual environment ``/autograder/labkit-venv``
  (images whose Python is externally managed refuse system-wide pip) and
  installs the project into it from ``/autograder/source``;
- ``run_autograder`` — Gradescope copies it to ``/autograder/run_autograder``
  and runs it for every submission: it grades ``/autograder/submission``
  (files at its top, in ``exercises/`` or in any sub-folder) and writes
  ``/autograder/results/results.json``;
- the project: ``labkit/``, ``models/``, ``exercises/`` (the stubs: the
  interface), every graded test (hidden ones included), ``conftest.py``,
  ``pyproject.toml``, ``README.md``, the data only hidden tests read
  (``tests/graded/hidden_data/``) and ``autograder.json`` (the topics).
  Never ``solutions/``.

Both scripts read ``$LABKIT_AUTOGRADER_ROOT`` (default ``/autograder``) for
every path, so the bundle can be tried on any machine against a fake root,
laid out as Gradescope lays it out. As root (Gradescope), the student worker
runs as user ``nobody``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
import zipfile
from collections.abc import Sequence
from pathlib import Path

from labkit.grading import release
from labkit.grading.paths import scrub_paths
from labkit.grading.plugin import VISIBILITIES
from labkit.submission import ROOT

__all__ = ["build_autograder", "main", "run", "validate_results"]

CONFIG = "autograder.json"
#: the virtual environment setup.sh makes, relative to the autograder root
VENV = "labkit-venv"

SETUP_SH = """\
#!/usr/bin/env bash
# Gradescope runs this once, as /autograder/source/setup.sh, when it builds the image.
set -euo pipefail
ROOT="${LABKIT_AUTOGRADER_ROOT:-/autograder}"
SOURCE="$ROOT/source"
if ! command -v python3 >/dev/null || ! python3 -m venv --help >/dev/null 2>&1; then
    apt-get update && apt-get install -y python3 python3-venv python3-pip
fi
# MuJoCo needs an OpenGL library to import its renderer; install EGL only where it is missing.
if command -v apt-get >/dev/null && ! ldconfig -p | grep -q 'libEGL.so.1'; then
    apt-get update && apt-get install -y libegl1 libgl1-mesa-dri
fi
# A virtual environment: images whose Python is externally managed refuse system-wide pip.
python3 -m venv "$ROOT/labkit-venv"
"$ROOT/labkit-venv/bin/python" -m pip install --no-cache-dir --upgrade pip || true
"$ROOT/labkit-venv/bin/python" -m pip install --no-cache-dir --no-compile "$SOURCE"
# Two caches written once into the image, side by side (2 cores: 62 s -> 46 s in all, idle):
# the installed packages' bytecode, which pip would write one file at a time (16 s), and numba's
# compiled passes of labkit, next to the sources (15 s); without them every submission would
# compile both again in each grading process.
"$ROOT/labkit-venv/bin/python" -m compileall -q -j 0 "$ROOT/labkit-venv/lib" >/dev/null &
compiling=$!
cd "$SOURCE" && "$ROOT/labkit-venv/bin/python" -c "import labkit, mujoco, pytest
from labkit.geometry.compiled import warm_up
warm_up()"
wait "$compiling" || true  # a file pip would also have skipped (it ignores what fails to compile)
"""

RUN_AUTOGRADER = """\
#!/usr/bin/env bash
# Gradescope copies this to /autograder/run_autograder and runs it for every submission.
ROOT="${LABKIT_AUTOGRADER_ROOT:-/autograder}"
cd "$ROOT/source" || exit 1
export LABKIT_WORKER_USER="${LABKIT_WORKER_USER:-nobody}"
exec "$ROOT/labkit-venv/bin/python" -m labkit.grading.autograder run "$ROOT" --source "$ROOT/source"
"""

_SOURCE_ITEMS = ("labkit", "models", "exercises", "conftest.py", "pyproject.toml", "README.md")
_IGNORED = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", ".pytest_cache")


def _stage(target: Path, root: Path, topics: Sequence[str]) -> None:
    """Lay out the bundle in ``target``: the zip's root, which becomes ``/autograder/source``."""
    target.mkdir(parents=True, exist_ok=True)
    for item in _SOURCE_ITEMS:
        path = root / item
        if path.is_dir():
            shutil.copytree(path, target / item, ignore=_IGNORED)
        elif path.is_file():
            shutil.copy2(path, target / item)
    graded = target / "tests" / "graded"
    graded.mkdir(parents=True)
    for topic in topics:
        shutil.copy2(root / "tests" / "graded" / f"test_{topic}.py", graded)
    hidden_data = root / release.HIDDEN_DATA
    if hidden_data.is_dir():  # what only hidden tests read; the student release leaves it out
        shutil.copytree(hidden_data, target / release.HIDDEN_DATA, ignore=_IGNORED)
    (target / CONFIG).write_text(json.dumps({"format": 1, "topics": list(topics)}, indent=2) + "\n")
    (target / "setup.sh").write_text(SETUP_SH)
    (target / "run_autograder").write_text(RUN_AUTOGRADER)


def build_autograder(
    out: str | Path, topics: Sequence[str] | None = None, root: str | Path = ROOT
) -> Path:
    """Write the Gradescope bundle for ``topics`` (default: every graded topic) to ``out``."""
    from labkit.grading.runner import graded_topics

    root = Path(root).resolve()
    topics = list(topics or graded_topics(root))
    unknown = sorted(set(topics) - set(graded_topics(root)))
    if unknown:
        raise ValueError(f"no graded tests for {', '.join(unknown)}")
    if (root / "solutions").is_dir() and release.stale_exercises(root):
        raise ValueError("exercises/ is out of date: run `labkit release` first")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="labkit-autograder-") as tmp:
        stage = Path(tmp)
        _stage(stage, root, topics)
        if (root / "solutions").is_dir():
            leaks = release.find_leaks(stage, release.solution_secrets(root))
            leaks += release.hint_leaks(root)
            if leaks:
                raise ValueError(
                    f"the bundle would contain solution text: {leaks[0].path}: {leaks[0].text}"
                )
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as bundle:
            for path in sorted(stage.rglob("*")):
                if path.is_file():
                    info = zipfile.ZipInfo(
                        str(path.relative_to(stage)), date_time=(2020, 1, 1, 0, 0, 0)
                    )
                    executable = path.name in ("setup.sh", "run_autograder")
                    info.external_attr = (0o755 if executable else 0o644) << 16
                    info.compress_type = zipfile.ZIP_DEFLATED
                    bundle.writestr(info, path.read_bytes())
    return out


# ------------------------------------------------------------------- checks
def validate_results(data) -> list[str]:
    """What is wrong with a Gradescope ``results.json`` structure (empty when it is valid)."""
    problems = []
    if not isinstance(data, dict):
        return ["results.json must hold a JSON object"]
    number = (int, float)
    if "score" in data and (
        not isinstance(data["score"], number) or isinstance(data["score"], bool)
    ):
        problems.append("score must be a number")
    for key in ("output",):
        if key in data and not isinstance(data[key], str):
            problems.append(f"{key} must be a string")
    for key in ("visibility", "stdout_visibility"):
        if key in data and data[key] not in VISIBILITIES:
            problems.append(f"{key} must be one of {', '.join(VISIBILITIES)}")
    tests = data.get("tests")
    if "score" not in data and tests is None:
        problems.append("either score or tests is required")
    if tests is not None:
        if not isinstance(tests, list):
            return [*problems, "tests must be a list"]
        for index, test in enumerate(tests):
            where = f"tests[{index}]"
            if not isinstance(test, dict):
                problems.append(f"{where} must be an object")
                continue
            for key in ("score", "max_score"):
                if key in test and not isinstance(test[key], number):
                    problems.append(f"{where}.{key} must be a number")
            if "name" in test and not isinstance(test["name"], str):
                problems.append(f"{where}.name must be a string")
            if "output" in test and not isinstance(test["output"], str):
                problems.append(f"{where}.output must be a string")
            if "visibility" in test and test["visibility"] not in VISIBILITIES:
                problems.append(f"{where}.visibility must be one of {', '.join(VISIBILITIES)}")
        if "score" in data and isinstance(data["score"], number):
            total = sum(t.get("score", 0) for t in tests if isinstance(t, dict))
            if abs(total - data["score"]) > 1e-9:
                problems.append(f"score {data['score']} is not the sum of the test scores {total}")
    return problems


# ---------------------------------------------------------------------- run
def run(autograder_root: str | Path, source: Path | None = None) -> dict:
    """Grade ``ROOT/submission`` and write ``ROOT/results/results.json``; the results.

    ``source`` is the bundle (``ROOT/source`` on Gradescope; by default the folder of the
    imported ``labkit``): its ``autograder.json`` names the topics and its tests are run.
    """
    from labkit.grading.archive import open_submission
    from labkit.grading.runner import grade

    started = time.monotonic()
    autograder_root = Path(autograder_root)
    source = Path(source) if source is not None else ROOT
    out = autograder_root / "results" / "results.json"
    config_path = source / CONFIG
    topics = json.loads(config_path.read_text())["topics"] if config_path.is_file() else None
    try:
        with open_submission(autograder_root / "submission", topics or []) as folder:
            report = grade(folder, topics, root=source)
        results = report.to_gradescope()
    except Exception as error:  # never leave Gradescope without a results.json
        results = {
            "score": 0.0,
            "execution_time": round(time.monotonic() - started, 3),
            "output": scrub_paths(
                f"the autograder could not grade this submission: {type(error).__name__}: {error}"
            ),
            "tests": [],
        }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    return results


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m labkit.grading.autograder run [ROOT] [--source DIR]`` (``run_autograder``)."""
    parser = argparse.ArgumentParser(prog="python -m labkit.grading.autograder")
    parser.add_argument("command", choices=["run"])
    parser.add_argument("root", nargs="?", default="/autograder", help="the autograder root")
    parser.add_argument("--source", default=None, help="the unzipped bundle (default: ROOT/source)")
    args = parser.parse_args(argv)
    source = Path(args.source) if args.source else Path(args.root) / "source"
    if not (source / CONFIG).is_file():
        source = ROOT  # an autograder run from a checkout (the tests), not from a bundle
    results = run(args.root, source)
    print(results.get("output", ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())

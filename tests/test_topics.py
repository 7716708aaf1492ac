# labkit: instructor-only
"""Every topic of the manifest (labkit.topics) has all of its parts, and README agrees."""

from __future__ import annotations

import importlib
import json
import re

import pytest

from labkit.grading.runner import collect, graded_topics
from labkit.submission import ROOT, topics
from labkit.topics import TOPICS, topic


def test_the_manifest_lists_every_topic_once():
    names = [t.name for t in TOPICS]
    assert len(names) == len(set(names))
    assert sorted(names) == graded_topics() == topics()
    with pytest.raises(ValueError, match="topics: warmup, planning"):
        topic("planing")


@pytest.mark.parametrize("entry", TOPICS, ids=lambda t: t.name)
def test_a_topic_has_all_of_its_parts(entry):
    for path in (entry.notebook_path, entry.solution, entry.exercise, entry.graded_tests):
        assert (ROOT / path).is_file(), f"{entry.name}: {path} is missing"
    assert (ROOT / entry.wrong_answers).is_dir(), f"{entry.name}: {entry.wrong_answers} is missing"
    for benchmark in entry.benchmarks:
        assert (ROOT / benchmark).is_file(), f"{entry.name}: {benchmark} is missing"
    importlib.import_module(entry.package)


@pytest.mark.parametrize("entry", TOPICS, ids=lambda t: t.name)
def test_a_notebook_teaches_with_its_package(entry):
    """The notebook imports its topic's package (or a module of it): the manifest names the
    library the topic is taught with."""
    notebook = json.loads((ROOT / entry.notebook_path).read_text())
    code = "\n".join("".join(c["source"]) for c in notebook["cells"] if c["cell_type"] == "code")
    package = re.escape(entry.package)
    pattern = rf"^\s*(from {package}(\.\w+)* import |import {package}\b)"
    assert re.search(pattern, code, re.MULTILINE), (
        f"{entry.notebook_path} never imports {entry.package}, the manifest's package of "
        f"{entry.name}"
    )


#: the cell tag that headless runs (nbmake, ``jupyter nbconvert --execute``) skip
SKIPPED = "skip-execution"


@pytest.mark.parametrize("entry", TOPICS, ids=lambda t: t.name)
def test_a_notebook_ends_with_its_check(entry):
    """The last code cell checks the notebook's own topic. Headless runs skip it, but for the
    warm-up's: the suite grades the reference on every graded test already (the six checks
    cost about 100 CPU-s of a CI run), and notebook 00 shows that a check runs from a kernel."""
    notebook = json.loads((ROOT / entry.notebook_path).read_text())
    *cells, last = [c for c in notebook["cells"] if c["cell_type"] == "code"]
    assert "".join(last["source"]).strip() == f'labkit.check("{entry.name}")', entry.notebook
    assert not [c["id"] for c in cells if SKIPPED in c["metadata"].get("tags", ())]
    assert (SKIPPED in last["metadata"].get("tags", ())) == (entry.name != "warmup")


@pytest.mark.parametrize("entry", TOPICS, ids=lambda t: t.name)
def test_readme_row_agrees(entry):
    readme = (ROOT / "README.md").read_text()
    rows = [line for line in readme.splitlines() if line.startswith(f"| `{entry.notebook}` |")]
    assert len(rows) == 1, f"README's table has no single row for {entry.notebook}"
    row = rows[0]
    assert f"`{entry.exercise}`" in row, row
    tests = collect([entry.name])
    total = sum(t.points for t in tests)
    hidden = sum(t.points for t in tests if t.visibility != "visible")
    match = re.search(r"(\d+) points, (\d+) of them hidden", row)
    assert match, f"README's row for {entry.notebook} must say 'N points, M of them hidden'"
    assert (float(match[1]), float(match[2])) == (total, hidden), (
        f"README says {match[1]} points ({match[2]} hidden) for {entry.name}; "
        f"the graded tests have {total:g} ({hidden:g} hidden)"
    )

"""Root conftest: loads labkit's grading plugin and makes a plain ``pytest`` grade the reference.

pytest accepts ``pytest_plugins`` only in the rootdir's conftest, hence this
file. When ``LABKIT_SUBMISSION`` is unset and ``solutions/`` exists (the
instructors' repository), the graded tests and notebooks run against the
reference; in a student release there is no ``solutions/`` and they run
against ``exercises/``.
"""

import os
from pathlib import Path

pytest_plugins = ["labkit.grading.plugin"]

if (
    not os.environ.get("LABKIT_SUBMISSION")
    and (Path(__file__).resolve().parent / "solutions").is_dir()
):
    os.environ["LABKIT_SUBMISSION"] = "solutions"


def pytest_configure(config):
    """A clean clone has no numba cache (beside ``labkit/geometry/compiled.py``): the passes
    are compiled here, once, before xdist's workers, the notebooks' kernels and the graders'
    servers each compile them side by side (27 s on one idle core; in a clean-clone CI run,
    four processes did, about 100 s of test time). Not in an xdist worker (its controller
    did it) nor in a grading run (``--labkit-results``: the grader's servers warm up)."""
    if hasattr(config, "workerinput") or config.getoption("labkit_results", None):
        return
    cache = Path(__file__).resolve().parent / "labkit" / "geometry" / "__pycache__"
    if not any(cache.glob("compiled.*.nbi")):
        from labkit.geometry.compiled import warm_up

        warm_up()


def pytest_collection_modifyitems(config, items):
    """Notebooks and the graded tests (run on the reference) are ``long``: the quick tier
    (``pytest -m "not long"``) skips them, and the tests marked so where they are defined.

    The order stays the collection's: moving every long test first made a clean-clone CI run
    slower (pytest 790 s → 830 s; its last 5 % of the tests then took 245 s, not 125)."""
    import pytest

    for item in items:
        if item.path.suffix == ".ipynb" or "graded" in item.path.parts:
            item.add_marker(pytest.mark.long)

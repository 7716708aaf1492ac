"""The pytest processes the grader starts: which test files, what environment and command
line, and how the process starts (see :mod:`labkit.grading.runner` for what it does with them).

The graded tests of a topic are ``tests/graded/test_<topic>.py``. Every run on them, the
collection and each run of the tests that remain after a crash alike, is one
``python -m pytest`` at the repository root with

- the environment of the grader without pytest's and coverage's variables, plugin
  autoloading off (no xdist), no bytecode written, a fixed hash seed, unbuffered output, the
  time scale, one thread for the solvers and BLAS (unless set), and the submission in
  ``LABKIT_SUBMISSION`` (none for the collection);
- the grading plugin, no ``addopts``, strict markers, short tracebacks, the results
  streamed to the grader (``--labkit-results``) and the time scale;
- its output drained into a bounded tail, in a session of its own, forked from the fork
  server of its test files where one accepts it (:mod:`labkit.grading.forkserver`).

Kept in one place because they must agree: a fork server forks only the runs whose
environment is its own but for :data:`~labkit.grading.forkserver.PER_RUN` (the submission, the
isolation switch, the time scale), so the server, the collection and the runs all take theirs
from :func:`environment`; and the collection, which sets the points, must see the tests that
the runs score.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path

from labkit.grading.forkserver import ForkServer, serving
from labkit.grading.process import Child
from labkit.grading.template import ENV_VAR as TEMPLATE_FD
from labkit.submission import ENV_VAR, ROOT

__all__ = [
    "LOG_TAIL",
    "command_line",
    "environment",
    "fork_server",
    "graded_files",
    "graded_topics",
    "start",
    "submission_topics",
]

#: how much of the runs' output is kept (its end)
LOG_TAIL = 20_000


def graded_topics(root: Path = ROOT) -> list[str]:
    """Topics with graded tests (``tests/graded/test_<topic>.py``)."""
    return sorted(
        p.stem.removeprefix("test_") for p in (root / "tests" / "graded").glob("test_*.py")
    )


def submission_topics(folder: str | os.PathLike, root: Path = ROOT) -> list[str]:
    """The graded topics for which ``folder`` holds a ``<topic>.py``."""
    return [t for t in graded_topics(root) if (Path(folder) / f"{t}.py").is_file()]


def graded_files(topics: Sequence[str], root: Path) -> list[Path]:
    """The graded test files of ``topics`` (:class:`ValueError` for a topic without one)."""
    valid = graded_topics(root)
    unknown = [t for t in topics if t not in valid]
    if unknown:
        raise ValueError(
            f"no graded tests for {', '.join(unknown)}; graded topics: {', '.join(valid) or 'none'}"
        )
    return [root / "tests" / "graded" / f"test_{t}.py" for t in topics]


def environment(submission: str | None, scale: float) -> dict[str, str]:
    """The environment of a run on ``submission`` (None: the collection)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "COV_"))}
    env.update(
        PYTEST_DISABLE_PLUGIN_AUTOLOAD="1",
        PYTHONDONTWRITEBYTECODE="1",
        PYTHONHASHSEED="0",
        PYTHONUNBUFFERED="1",
        LABKIT_TIME_SCALE=repr(scale),
    )
    # One thread for the solvers and BLAS, as in the student worker: graded runs go side by side
    # (two processes, each with its worker), and on cito's tests OpenMP's spinning threads
    # doubled the CPU time (18.5 s for 11.6 s of wall time) without a gain in wall time.
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(name, "1")
    env.pop(ENV_VAR, None)
    env.pop(TEMPLATE_FD, None)  # a descriptor of this process's, not the run's
    if submission is not None:
        env[ENV_VAR] = submission
    return env


def command_line(root: Path, stream: Path | str, scale: float, args: Sequence[str]) -> list[str]:
    """The command line of a run that streams its results to ``stream``."""
    return [
        sys.executable,
        "-m",
        "pytest",
        f"--rootdir={root}",
        "-p",
        "labkit.grading.plugin",
        "-o",
        "addopts=",
        "--strict-markers",
        "-q",
        "-s",
        "--tb=short",
        "-W",
        "ignore::DeprecationWarning",
        f"--labkit-results={stream}",
        f"--labkit-time-scale={scale!r}",
        *args,
    ]


def start(
    command: list[str],
    root: Path,
    env: dict[str, str],
    pass_fds: Sequence[int] = (),
    server: ForkServer | None = None,
) -> Child:
    """A pytest subprocess whose output is drained into a bounded tail (forked from
    ``server`` where it accepts the run)."""
    return Child(command, cwd=root, env=env, tail=LOG_TAIL, pass_fds=pass_fds, server=server)


def fork_server(topics: Sequence[str], root: Path, scale: float):
    """The fork server for runs on the test files of ``topics`` (None: fresh processes)."""
    return serving(graded_files(topics, root), root, environment(None, scale))

"""A template of the student worker: one process, started as a worker is, that has imported
what a submission of its topics imports, and forks one worker per grading session.

A worker started fresh (:class:`~labkit.grading.sandbox.WorkerProcess`) spends 0.3 s
(warm-up) to 0.8 s (trajopt) on its Python, numpy, labkit and the topic's library before the
submission's first line runs, and about a second more where numba's cached passes load
(planning), measured on the 2-core CI machine; the suite's wrong answers start about 250
workers, a batch one per topic and submission. A fork server that is kept for many gradings
(:func:`labkit.grading.forkserver.kept`: a batch, the suite's wrong answers) therefore starts a
:class:`WorkerTemplate` beside itself (one grading alone starts about as many workers as it
has processes, and the template's imports cost about what it would save there: grading the
reference on all seven topics took 111 and 131 CPU-s with fresh workers, 143 and 112 forked):

- it is started as a worker is: ``python -I -S``, the worker's scrubbed environment, a
  private copy of ``labkit/`` and ``models/`` on a ``sys.path`` without the repository root;
- it imports numpy, labkit and the top-level imports of each topic's ``exercises/<topic>.py``
  (read with :mod:`ast`), and runs numba's passes once where they were imported; it never
  imports a submission, the exercises or the reference;
- it forks a worker for each grading run that asks (:mod:`labkit.grading.forking`); the
  runs reach it through the descriptor named by ``LABKIT_TEMPLATE_FD``, which the fork
  server passes to each run it forks.

A forked worker is the worker :class:`~labkit.grading.sandbox.WorkerProcess` would have
started but for what it has already imported: a session of its own, its two pipes and its
output only, its own working directory and environment, then the worker's user
(``LABKIT_WORKER_USER``: the template runs as the grader does, so its copy of labkit and its
numba cache are not the worker's to write), then :func:`labkit.grading.worker.main` with its
limits and ``PR_SET_PDEATHSIG`` towards the template. The template kills a worker whose
grader's end of the status socket closes (the grader died, even by ``SIGKILL``), and its
workers die with it. A forked worker loads numba's cached passes but never writes the cache:
a pass it must compile is compiled in its memory only, so nothing one worker does reaches
the next through the template's files.

``LABKIT_WORKER_TEMPLATE=0`` in the grader's environment turns it off (workers then start
fresh, as they do wherever the run was not forked from a server).

Measured on the 2-core machine: a worker's start to its first call took 0.30 (warm-up), 0.53
(PF), 0.63 (trajopt), 0.68 (planning) and 0.75 s (imitation) fresh, 0.02 s forked; the suite's
wrong answers (one rotation, runs back to back) 438 s and 861 CPU-s with fresh workers, 353 s
and 688 CPU-s forked.
"""

from __future__ import annotations

import functools
import gc
import json
import os
import socket
import stat
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from labkit.grading import forking

__all__ = ["ENV_VAR", "SWITCH", "Template", "WorkerTemplate", "connected", "enabled"]

#: ``LABKIT_WORKER_TEMPLATE=0`` in the grader's environment: no templates
SWITCH = "LABKIT_WORKER_TEMPLATE"
#: the grader run's variable: the descriptor of its template's control socket (set by the fork
#: server that forked the run; the runner drops it from every run's environment it builds)
ENV_VAR = "LABKIT_TEMPLATE_FD"
#: how long (s) a run waits for the template to fork its worker (it may still be importing)
START_LIMIT = 60.0

#: what ``python -I -S -c`` runs; ``sys.argv[1]`` is the JSON configuration
BOOT = (
    "import json, sys\n"
    "config = json.loads(sys.argv[1])\n"
    "sys.path[:0] = config['path']\n"
    "from labkit.grading.template import _main\n"
    "_main(config)\n"
)


# ------------------------------------------------------------- the fork server's side
class WorkerTemplate:
    """The template process of ``topics`` (started by a fork server; see the module
    docstring): :attr:`fd` is the control socket the runs are handed."""

    def __init__(self, topics: Sequence[str], root: Path):
        from labkit.grading.sandbox import Staging, site_folders, worker_environment, worker_user

        root = Path(root)
        self.staging = Staging.create(root, None, for_worker_user=False)
        self._control, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        exercises = [root / "exercises" / f"{topic}.py" for topic in topics]
        config = {
            "path": [str(self.staging.lib), *site_folders()],
            "control": theirs.fileno(),
            "preload": [str(path) for path in exercises if path.is_file()],
            # a worker of another user could not choose numba's cache next to the sources
            # (numba takes a folder only if it could write there), so it would compile
            "modules": _numba_modules(root) if worker_user() is not None else [],
            "staging": str(self.staging.base),  # the template removes it when it stops
        }
        try:  # its output goes where the fork server's goes; it needs no thread to drain it
            self.process = subprocess.Popen(
                [sys.executable, "-I", "-S", "-c", BOOT, json.dumps(config)],
                cwd=self.staging.home,
                env=worker_environment(self.staging.home),
                stdin=subprocess.DEVNULL,
                pass_fds=[theirs.fileno()],
                start_new_session=True,
            )
        finally:
            theirs.close()

    @property
    def fd(self) -> int:
        return self._control.fileno()

    def close(self, wait: float = 0.0) -> None:
        """Close the control socket: the template stops once its last worker has exited
        (waited for up to ``wait`` s, so that its parent reaps it)."""
        self._control.close()
        try:
            self.process.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            pass

    def forget(self) -> None:
        """In a process forked after the control socket's descriptor was closed or moved:
        let go of it without closing it."""
        self._control.detach()


def _numba_modules(root: Path) -> list[str]:
    """The labkit modules that import numba at their top level (their passes are cached)."""
    found = []
    for path in sorted((root / "labkit").rglob("*.py")):
        if any(module == "numba" for module, _ in forking.top_imports(path)):
            parts = path.relative_to(root).with_suffix("").parts
            found.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return found


def enabled() -> bool:
    """Whether fork servers start a template (unless ``LABKIT_WORKER_TEMPLATE=0``)."""
    return os.environ.get(SWITCH, "1").strip() not in ("0", "")


# --------------------------------------------------------------- the grader's side
class Template:
    """A grader run's handle on its template (see :func:`connected`), used as a
    :class:`~labkit.grading.process.Child` server: :meth:`accepts`, :meth:`spawn`."""

    def __init__(self, fd: int):
        self._control = socket.socket(fileno=fd)
        self._lock = threading.Lock()
        self.broken = False

    def accepts(self, command: Sequence[str], cwd, env: dict[str, str]) -> bool:
        """Whether ``command`` is the worker's (``python -I -S -c BOOT CONFIG``)."""
        from labkit.grading.worker import BOOT as WORKER_BOOT

        return not self.broken and list(command[:5]) == [
            sys.executable,
            "-I",
            "-S",
            "-c",
            WORKER_BOOT,
        ]

    def spawn(
        self,
        command: Sequence[str],
        cwd,
        env: dict[str, str],
        pass_fds=(),
        user=None,
        group=None,
        extra_groups=(),
    ) -> forking.Forked:
        """Fork the worker of ``command`` from the template, as ``user``:``group`` if given
        (with no supplementary groups: ``extra_groups`` must be empty)."""
        if extra_groups:
            raise OSError("a worker forked from the template has no supplementary groups")
        message = {
            "config": command[5],
            "cwd": str(cwd),
            "env": env,
            "fds": list(pass_fds),
            "user": [user, group] if user is not None else None,
        }
        try:
            return forking.request(
                self._control, self._lock, message, pass_fds, list(command), START_LIMIT
            )
        except OSError:
            self.broken = True  # the next workers start fresh
            raise

    def close(self) -> None:
        """Let go of the template (workers forked from it go on)."""
        self.broken = True
        self._control.close()


@functools.lru_cache(maxsize=1)
def connected() -> Template | None:
    """This run's template: the one whose control socket ``LABKIT_TEMPLATE_FD`` names
    (set by the fork server that forked the run), else None."""
    value = os.environ.get(ENV_VAR, "").strip()
    if not value.isdigit():
        return None
    try:
        if not stat.S_ISSOCK(os.fstat(int(value)).st_mode):
            return None
    except OSError:
        return None
    return Template(int(value))


# ------------------------------------------------------------- the template's side
def _preload(files: Sequence[str], modules: Sequence[str]) -> None:
    import numpy  # noqa: F401

    import labkit  # noqa: F401

    for module in modules:
        __import__(module)
    forking.preload([Path(f) for f in files])


def _never_write_numba_cache() -> None:
    """In a forked worker: numba's cached passes still load, but nothing is written back (a
    pass compiled here stays in this process)."""
    caching = sys.modules.get("numba.core.caching")
    if caching is not None:
        caching.Cache.save_overload = lambda self, sig, data: None


def _main(config: dict) -> None:
    """The template: preload, then fork a worker per request until every run has closed and
    every worker has exited; then remove its folders."""
    import shutil

    control = socket.socket(fileno=config["control"])
    try:
        _preload(config["preload"], config["modules"])
    except BaseException as error:  # the runs' requests fail, and their workers start fresh
        print(f"labkit: the worker template stops: {type(error).__name__}: {error}", flush=True)
        run = None
    else:
        gc.collect()
        gc.freeze()  # the workers share these pages with the template instead of copying them
        template = os.getpid()
        run = forking.serve(control, lifelines=True)
    if run is not None:
        _become(*run, template)
    else:
        shutil.rmtree(config["staging"], ignore_errors=True)


def _become(request: dict, fds: list[int], template: int) -> None:
    """In the forked child: become the worker that ``request``'s configuration describes."""
    import tempfile

    forking.adopt(request, fds)
    if request.get("user") is not None:  # first of all: nothing runs as the template's user
        uid, gid = request["user"]
        os.setgroups([])
        os.setgid(gid)
        os.setuid(uid)
    tempfile.tempdir = None  # the worker's own TMPDIR, not the template's
    _never_write_numba_cache()
    config = json.loads(request["config"])
    config["parent"] = template  # its parent is the template, which watches the grader
    sys.argv = ["-c", request["config"]]
    from labkit.grading.worker import main

    main(config)

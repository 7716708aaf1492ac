"""A fork server for the grader's pytest runs: one process imports what they import, then
forks one child per run.

A fresh ``python -m pytest`` on a topic's graded tests spends 0.8 s (warmup) to 2.8 s
(imitation) of CPU importing pytest and the topic's library before its first test (measured
on the 2-core CI machine), and grading one submission starts several: the collection, then one
run per grading process, and again after a crash. A :class:`ForkServer` is a Python process
started once, with the runs' environment and working directory, that imports

- pytest, and
- every module that the graded test files, the root ``conftest.py`` and the grading plugin
  import at their top level (read from their sources; the files themselves are not run),
  and numba's compiled passes of ``labkit.geometry.compiled`` where that was imported (the
  warm-up a grading session starts with),

and then forks a child for each run. The child becomes the run that ``python -m pytest ARGS``
would have been: a session and process group of its own, standard input from ``/dev/null``,
standard output and error into the grader's pipe, no descriptors but the ones passed, the
run's environment, working directory and arguments, and the interpreter's normal exit
(``atexit``, the exit code). It differs from a fresh process only in what it has already
imported and compiled, and, where the server is kept (:func:`kept`), its files hold graded
tests and submissions run isolated, in one more descriptor: the control socket of the
server's worker template (:mod:`labkit.grading.template`), named by ``LABKIT_TEMPLATE_FD``,
from which the run's student workers are forked. The server never imports a submission, the
exercises or the reference, nor a module that pytest would rewrite the assertions of (a test
file, a conftest, the plugin):
where the preload did, or failed, the server is not used and the runs start fresh.

Linux only (forking a process that has loaded the system libraries is not safe on macOS);
``LABKIT_FORK_SERVER=0`` turns it off. A grading call starts a server for its own runs and
stops it at its end; inside :func:`kept` the servers outlive the calls (a batch, the suite's
wrong answers) and are reused by later calls on the same test files.
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import socket
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from labkit.grading import forking
from labkit.grading.forking import Forked
from labkit.grading.process import Child

__all__ = ["PER_RUN", "ForkServer", "enabled", "keeping", "kept", "serving"]

#: environment variables a run may set differently from its server's (read only at run time)
PER_RUN = ("LABKIT_SUBMISSION", "LABKIT_ISOLATION", "LABKIT_TIME_SCALE")
_PLUGIN = "labkit.grading.plugin"
#: how long (s) the server may take to import before the runs start fresh instead
START_LIMIT = 120.0

#: what ``python -c`` runs in the server; ``sys.argv[1]`` is the JSON configuration
BOOT = (
    "import json, os, sys\n"
    "sys.path[0] = os.getcwd()\n"
    "from labkit.grading.forkserver import _main\n"
    "_main(json.loads(sys.argv[1]))\n"
)


def enabled() -> bool:
    """Whether grading forks its pytest runs from a server: on Linux, unless
    ``LABKIT_FORK_SERVER=0``."""
    return sys.platform.startswith("linux") and os.environ.get(
        "LABKIT_FORK_SERVER", "1"
    ).strip() not in ("0", "")


# ------------------------------------------------------------------ the grader's side
class ForkServer:
    """A server process that has imported what the pytest runs on ``files`` import (see the
    module docstring); :meth:`spawn` forks a run from it."""

    def __init__(
        self, files: Sequence[Path], root: Path, env: dict[str, str], *, template: bool = False
    ):
        self.root, self.env = Path(root), dict(env)
        self._lock = threading.Lock()
        self._control, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        config = {
            "control": theirs.fileno(),
            "preload": [str(f) for f in files] + [str(self.root / "conftest.py")],
            "template": template,
        }
        try:
            self.child = Child(
                [sys.executable, "-c", BOOT, json.dumps(config)],
                cwd=self.root,
                env=self.env,
                tail=20_000,
                pass_fds=[theirs.fileno()],
            )
        finally:
            theirs.close()
        self._control.settimeout(START_LIMIT)
        try:
            reply = json.loads(self._control.recv(forking.MESSAGE) or b'{"error": "exited"}')
        except (OSError, ValueError) as error:
            reply = {"error": repr(error)}
        self._control.settimeout(None)
        #: why the server cannot be used (None: ready)
        self.error: str | None = reply.get("error")
        #: the modules it imported for the runs
        self.preloaded: list[str] = list(reply.get("preloaded", []))
        #: whether it started a worker template for its runs (labkit.grading.template)
        self.template = bool(reply.get("template"))
        if self.error is not None:
            self.close()

    @property
    def ready(self) -> bool:
        return self.error is None and self.child.proc.poll() is None

    def accepts(self, command: Sequence[str], cwd, env: dict[str, str]) -> bool:
        """Whether a run of ``command`` in ``cwd`` with ``env`` can be forked from this server:
        ``python -m pytest``, the server's folder, and its environment but :data:`PER_RUN`."""
        return (
            self.ready
            and list(command[:3]) == [sys.executable, "-m", "pytest"]
            and Path(cwd).resolve() == self.root.resolve()
            and _without_per_run(env) == _without_per_run(self.env)
        )

    def spawn(
        self, command: Sequence[str], cwd, env: dict[str, str], pass_fds=(), **popen
    ) -> Forked:
        """Fork the run of ``command`` (see :meth:`accepts`); its output goes to a new pipe."""
        if popen:
            raise OSError(f"a forked run cannot take {', '.join(popen)}")
        message = {"argv": list(command[3:]), "cwd": str(cwd), "env": env, "fds": list(pass_fds)}
        return forking.request(
            self._control, self._lock, message, pass_fds, list(command), START_LIMIT
        )

    def close(self) -> None:
        """Stop the server (its runs go on to their end)."""
        with contextlib.suppress(OSError):
            self._control.close()
        self.child.finish(timeout=10)


def _without_per_run(env: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k not in PER_RUN}


# --------------------------------------------------------------------- servers in use
_kept: dict[tuple, ForkServer] | None = None
_kept_lock = threading.Lock()


@contextlib.contextmanager
def kept() -> Iterator[None]:
    """Within: servers started by :func:`serving` stay up and are reused by later calls on
    the same files, folder and environment; all are stopped when the outermost exits."""
    global _kept
    with _kept_lock:
        outer, _kept = _kept is None, _kept if _kept is not None else {}
    try:
        yield
    finally:
        if outer:
            with _kept_lock:
                servers, _kept = list(_kept.values()), None
            for server in servers:
                server.close()


def keeping() -> bool:
    """Whether :func:`kept` is open (a server started now would serve later calls too)."""
    return _kept is not None


@contextlib.contextmanager
def serving(files: Sequence[Path], root: Path, env: dict[str, str]) -> Iterator[ForkServer | None]:
    """A server for runs on ``files`` from ``root`` with ``env`` (but :data:`PER_RUN`), or
    None where forking is off or the server could not be used (the runs then start fresh)."""
    if not enabled():
        yield None
        return
    stamp = tuple((str(f), f.stat().st_mtime_ns, f.stat().st_size) for f in map(Path, files))
    key = (str(Path(root).resolve()), stamp, tuple(sorted(_without_per_run(env).items())))
    with _kept_lock:
        server = _kept.get(key) if _kept is not None else None
    owned = server is None or not server.ready
    if owned:
        # a worker template where the server is kept: one grading starts about as many
        # workers as it has processes, and the template's imports cost about what it saves
        server = ForkServer(files, root, _without_per_run(env), template=keeping())
        with _kept_lock:  # kept, unless another call kept a ready one for the key meanwhile
            other = _kept.get(key) if _kept is not None else None
            if _kept is not None and server.ready and not (other and other.ready):
                _kept[key], owned = server, False
                if other is not None:
                    other.close()
    try:
        yield server if server.ready else None
    finally:
        if owned:
            server.close()


# ------------------------------------------------------------------- the server's side
def _preload(files: Sequence[str]) -> list[str]:
    import importlib.util

    import pytest  # noqa: F401  (what every run imports first)

    sources = [Path(f) for f in files]
    spec = importlib.util.find_spec(_PLUGIN)
    if spec is not None and spec.origin:
        sources.append(Path(spec.origin))
    return forking.preload(sources, (*forking.REFUSED, _PLUGIN))


def _main(config: dict) -> None:
    """The server: preload, say so, start the worker template, then fork a child per request
    until the grader closes."""
    control = socket.socket(fileno=config["control"])
    try:
        preloaded = _preload(config["preload"])
    except BaseException as error:  # reported, and the runs start fresh
        control.send(json.dumps({"error": f"{type(error).__name__}: {error}"}).encode())
        return
    gc.collect()
    gc.freeze()  # the children share these pages with the server instead of copying them
    template = _start_template(config["preload"]) if config.get("template") else None
    ready = {"ready": True, "preloaded": preloaded, "template": template is not None}
    control.send(json.dumps(ready).encode())
    run = forking.serve(control)
    if run is not None:
        _become(*run, template)
    elif template is not None:
        template.close(wait=10.0)  # reaped here once its workers are done


def _start_template(files: Sequence[str]):
    """The worker template for the topics of the graded test files among ``files`` (see
    :mod:`labkit.grading.template`), or None where workers start fresh."""
    from labkit.grading import process, template

    topics = [
        path.stem.removeprefix("test_")
        for path in map(Path, files)
        if path.parent.name == "graded" and path.stem.startswith("test_")
    ]
    if not (topics and process.isolation_enabled() and template.enabled()):
        return None
    try:
        return template.WorkerTemplate(topics, Path.cwd())
    except OSError as error:
        print(f"labkit: no worker template: {error}", flush=True)
        return None


def _become(request: dict, fds: list[int], template) -> None:
    """In the forked child: become ``python -m pytest ARGV`` as :class:`Child` starts it, with
    the worker template's control socket (if any) named by ``LABKIT_TEMPLATE_FD``."""
    import runpy

    from labkit.grading.template import ENV_VAR

    keep = [template.fd] if template is not None else []
    # only what the run is given stays open, each at the number the grader gave it
    kept = forking.adopt(request, fds, keep)  # standard input is the server's, /dev/null
    if template is not None:
        template.forget()
    # sys.path[0] is the folder already (BOOT, accepts)
    if kept:
        os.environ[ENV_VAR] = str(kept[0])
    sys.argv = ["-m", *request["argv"]]
    runpy.run_module("pytest", run_name="__main__", alter_sys=True)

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
imported and compiled. The server never imports a submission, the exercises or the reference, nor a
module that pytest would rewrite the assertions of (a test file, a conftest, the plugin):
where the preload did, or failed, the server is not used and the runs start fresh.

Linux only (forking a process that has loaded the system libraries is not safe on macOS);
``LABKIT_FORK_SERVER=0`` turns it off. A grading call starts a server for its own runs and
stops it at its end; inside :func:`kept` the servers outlive the calls (a batch, the suite's
wrong answers) and are reused by later calls on the same test files.
"""

from __future__ import annotations

import ast
import contextlib
import gc
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from labkit.grading.process import Child

__all__ = ["PER_RUN", "ForkServer", "enabled", "keeping", "kept", "serving"]

#: environment variables a run may set differently from its server's (read only at run time)
PER_RUN = ("LABKIT_SUBMISSION", "LABKIT_ISOLATION", "LABKIT_TIME_SCALE")
#: module names whose import by the preload means the server must not be used: a submission,
#: the exercises, the reference, and what pytest rewrites the assertions of
_REFUSED = ("_labkit_submission_", "exercises", "solutions", "test_", "conftest")
_PLUGIN = "labkit.grading.plugin"
_MESSAGE = 1 << 20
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
class _Forked:
    """The :class:`subprocess.Popen`-like handle of a forked run (``pid``, ``stdout``,
    ``returncode``, :meth:`poll`, :meth:`wait`, :meth:`kill`): its exit status comes from the
    server, which reaps it."""

    def __init__(self, args: list[str], pid: int, stdout, status: socket.socket):
        self.args, self.pid, self.stdout = args, pid, stdout
        self.returncode: int | None = None
        self._status = status

    def _check(self, timeout: float | None) -> bool:
        if self.returncode is not None:
            return True
        self._status.settimeout(timeout)
        try:
            data = self._status.recv(4096)
        except (BlockingIOError, TimeoutError):
            return False
        if data:
            self.returncode = int(json.loads(data)["exit"])
        else:  # the server died first: the status is lost, and the run goes with it
            self.kill()
            self.returncode = -signal.SIGKILL
        self._status.close()
        return True

    def poll(self) -> int | None:
        self._check(0.0)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._check(timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)


class ForkServer:
    """A server process that has imported what the pytest runs on ``files`` import (see the
    module docstring); :meth:`spawn` forks a run from it."""

    def __init__(self, files: Sequence[Path], root: Path, env: dict[str, str]):
        self.root, self.env = Path(root), dict(env)
        self._lock = threading.Lock()
        self._control, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        config = {
            "control": theirs.fileno(),
            "preload": [str(f) for f in files] + [str(self.root / "conftest.py")],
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
            reply = json.loads(self._control.recv(_MESSAGE) or b'{"error": "exited"}')
        except (OSError, ValueError) as error:
            reply = {"error": repr(error)}
        self._control.settimeout(None)
        #: why the server cannot be used (None: ready)
        self.error: str | None = reply.get("error")
        #: the modules it imported for the runs
        self.preloaded: list[str] = list(reply.get("preloaded", []))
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

    def spawn(self, command: Sequence[str], cwd, env: dict[str, str], pass_fds=()) -> _Forked:
        """Fork the run of ``command`` (see :meth:`accepts`); its output goes to a new pipe."""
        read, write = os.pipe()
        status, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        request = {"argv": list(command[3:]), "cwd": str(cwd), "env": env, "fds": list(pass_fds)}
        try:
            with self._lock:
                socket.send_fds(
                    self._control,
                    [json.dumps(request).encode()],
                    [write, theirs.fileno(), *pass_fds],
                )
            status.settimeout(START_LIMIT)
            reply = json.loads(status.recv(4096) or b'{"error": "the fork server exited"}')
        except (OSError, ValueError) as error:
            reply = {"error": repr(error)}
        finally:
            os.close(write)
            theirs.close()
        if "pid" not in reply:
            os.close(read)
            status.close()
            raise OSError(f"the fork server could not start the run: {reply.get('error')}")
        return _Forked(list(command), int(reply["pid"]), open(read, "rb"), status)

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
        server = ForkServer(files, root, _without_per_run(env))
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
def _top_imports(path: Path) -> list[tuple[str, list[str]]]:
    """The absolute imports at the top level of the file (``(module, names)``)."""
    if not path.is_file():
        return []
    found = []
    for node in ast.parse(path.read_text(), str(path)).body:
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.module, [a.name for a in node.names if a.name != "*"]))
    return found


def _preload(files: Sequence[str]) -> list[str]:
    import importlib.util

    import pytest  # noqa: F401  (what every run imports first)

    sources = [Path(f) for f in files]
    spec = importlib.util.find_spec(_PLUGIN)
    if spec is not None and spec.origin:
        sources.append(Path(spec.origin))
    done = []
    for source in sources:
        for module, names in _top_imports(source):
            if module == _PLUGIN or module.startswith(_REFUSED) or module in done:
                continue
            __import__(module, fromlist=names)
            done.append(module)
    loaded = [name for name in sys.modules if name == _PLUGIN or name.startswith(_REFUSED)]
    if loaded:
        raise ImportError(f"the preload imported {', '.join(sorted(loaded))}")
    if "labkit.geometry.compiled" in sys.modules:  # what a grading session's start does first
        sys.modules["labkit.geometry.compiled"].warm_up()
    return done


def _main(config: dict) -> None:
    """The server: preload, say so, then fork a child per request until the grader closes."""
    control = socket.socket(fileno=config["control"])
    try:
        preloaded = _preload(config["preload"])
    except BaseException as error:  # reported, and the runs start fresh
        control.send(json.dumps({"error": f"{type(error).__name__}: {error}"}).encode())
        return
    gc.collect()
    gc.freeze()  # the children share these pages with the server instead of copying them
    control.send(json.dumps({"ready": True, "preloaded": preloaded}).encode())
    run = _serve(control)
    if run is not None:
        _become(*run)


def _serve(control: socket.socket):
    """Fork the requests from ``control``; in a child, return its ``(request, fds)``."""
    wake_read, wake_write = os.pipe()
    for fd in (wake_read, wake_write):
        os.set_blocking(fd, False)
    signal.set_wakeup_fd(wake_write)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    children: dict[int, socket.socket] = {}
    while True:
        readable, _, _ = select.select([control, wake_read], [], [])
        with contextlib.suppress(BlockingIOError):
            os.read(wake_read, 4096)
        _reap(children)
        if control not in readable:
            continue
        try:
            message, fds, _, _ = socket.recv_fds(control, _MESSAGE, 64)
        except OSError:
            message, fds = b"", []
        if not message:  # the grader closed: stop (the runs are the grader's to end)
            return None
        status = socket.socket(fileno=fds[1])
        try:
            pid = os.fork()
        except OSError as error:
            status.send(json.dumps({"error": str(error)}).encode())
            pid = -1
        if pid == 0:  # the run: nothing of the server's stays open in it
            signal.signal(signal.SIGCHLD, signal.SIG_DFL)
            signal.set_wakeup_fd(-1)
            for sock in [control, status, *children.values()]:
                sock.close()
            os.close(wake_read)
            os.close(wake_write)
            return json.loads(message), [fds[0], *fds[2:]]
        for fd in [fds[0], *fds[2:]]:
            os.close(fd)
        if pid > 0:
            status.send(json.dumps({"pid": pid}).encode())
            children[pid] = status
        else:
            status.close()


def _reap(children: dict[int, socket.socket]) -> None:
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        sock = children.pop(pid, None)
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.send(json.dumps({"exit": os.waitstatus_to_exitcode(status)}).encode())
            sock.close()


def _become(request: dict, fds: list[int]) -> None:
    """In the forked child: become ``python -m pytest ARGV`` as :class:`Child` starts it."""
    import fcntl  # here: Windows has none, and imports this module too
    import runpy

    os.setsid()
    output, passed = fds[0], fds[1:]
    # only what the run is given stays open, each at the number the grader gave it
    keep = {output, *passed}
    for name in os.listdir("/proc/self/fd"):
        fd = int(name)
        if fd > 2 and fd not in keep:
            with contextlib.suppress(OSError):
                os.close(fd)
    floor = max([*request["fds"], *keep, 2]) + 1
    moved = [fcntl.fcntl(fd, fcntl.F_DUPFD, floor) for fd in [output, *passed]]
    for fd in keep:
        os.close(fd)
    # standard input is the server's, /dev/null
    os.dup2(moved[0], 1)
    os.dup2(moved[0], 2)
    for fd, target in zip(moved[1:], request["fds"], strict=True):
        os.dup2(fd, target)
    for fd in moved:
        os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])  # sys.path[0] is the folder already (BOOT, accepts)
    sys.argv = ["-m", *request["argv"]]
    runpy.run_module("pytest", run_name="__main__", alter_sys=True)

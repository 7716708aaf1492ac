"""Forking a process from a server that has already imported what it needs: the protocol the
grader's two servers share (:mod:`labkit.grading.forkserver` for the pytest runs,
:mod:`labkit.grading.template` for the student workers).

A server reads requests from a ``SOCK_SEQPACKET`` control socket: a JSON message with the
child's ``argv``, ``cwd``, ``env`` and the numbers its descriptors are to have (``fds``), and,
as ancillary data, the write end of the child's output pipe, the server's end of a *status*
socket, and the descriptors the child is to keep. The server forks, answers ``{"pid": n}`` on
the status socket and, when it reaps the child, ``{"exit": code}`` (:func:`os.waitstatus_to_exitcode`:
negative for a signal, as :attr:`subprocess.Popen.returncode`). The requester holds the other
end of the status socket in a :class:`Forked` handle, which waits, polls and kills as a
:class:`subprocess.Popen` does. Messages on a ``SOCK_SEQPACKET`` socket arrive whole, so many
requesters (threads, or processes that were handed the socket) can share one control socket.

With ``lifelines`` the status socket also ties the child to its requester: when the
requester's end closes before the child has exited (the requester died, even by
``SIGKILL``, or dropped its handle), the server kills the child's process group. A worker
caught in an endless loop then dies with the grader that started it, as it does through
``PR_SET_PDEATHSIG`` when the grader is its parent.
"""

from __future__ import annotations

import ast
import contextlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

__all__ = ["MESSAGE", "REFUSED", "Forked", "adopt", "preload", "request", "serve", "top_imports"]

#: the largest request (bytes)
MESSAGE = 1 << 20
#: module names a server's preload must never import: a submission, the exercises, the
#: reference, and what pytest rewrites the assertions of (a test file, a conftest)
REFUSED = ("_labkit_submission_", "exercises", "solutions", "test_", "conftest")


class Forked:
    """The :class:`subprocess.Popen`-like handle of a forked child (``pid``, ``stdout``,
    ``returncode``, :meth:`poll`, :meth:`wait`, :meth:`kill`, :meth:`send_signal`): its exit
    status comes from the server, which reaps it."""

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
        else:  # the server died first: the status is lost, and the child goes with it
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

    def send_signal(self, number: int) -> None:
        if self.returncode is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(self.pid, number)

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.pid, signal.SIGKILL)


def request(
    control: socket.socket,
    lock: threading.Lock,
    message: dict,
    pass_fds: Sequence[int],
    args: list[str],
    limit: float,
) -> Forked:
    """Ask the server behind ``control`` for a child (``message``: its ``argv``, ``cwd``,
    ``env``, ``fds`` and what else the server reads); its output goes to a new pipe. Raises
    :class:`OSError` when the server does not answer with a pid within ``limit`` s."""
    read, write = os.pipe()
    status, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    try:
        with lock:
            socket.send_fds(
                control, [json.dumps(message).encode()], [write, theirs.fileno(), *pass_fds]
            )
        status.settimeout(limit)
        reply = json.loads(status.recv(4096) or b'{"error": "the server exited"}')
    except (OSError, ValueError) as error:
        reply = {"error": repr(error)}
    finally:
        os.close(write)
        theirs.close()
    if "pid" not in reply:
        os.close(read)
        status.close()
        raise OSError(f"the server could not start the child: {reply.get('error')}")
    return Forked(args, int(reply["pid"]), open(read, "rb"), status)


def serve(control: socket.socket, *, lifelines: bool = False):
    """Fork the requests from ``control`` until it closes; in a child, return its
    ``(request, fds)`` (``fds``: the output pipe, then the descriptors it keeps); in the
    server, return None once ``control`` has closed and, with ``lifelines``, every child has
    exited."""
    wake_read, wake_write = os.pipe()
    for fd in (wake_read, wake_write):
        os.set_blocking(fd, False)
    signal.set_wakeup_fd(wake_write)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    children: dict[int, socket.socket] = {}
    open_control = True
    while open_control or (lifelines and children):
        watched = [wake_read, *([control] if open_control else [])]
        if lifelines:
            watched += children.values()
        readable, _, _ = select.select(watched, [], [])
        with contextlib.suppress(BlockingIOError):
            os.read(wake_read, 4096)
        _reap(children)
        for pid, status in list(children.items()):
            if status in readable:  # the requester's end closed: the child goes too
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.killpg(pid, signal.SIGKILL)
        if not open_control or control not in readable:
            continue
        try:
            message, fds, _, _ = socket.recv_fds(control, MESSAGE, 64)
        except OSError:
            message, fds = b"", []
        if not message:  # the requesters closed: no more children
            open_control = False
            continue
        status = socket.socket(fileno=fds[1])
        try:
            pid = os.fork()
        except OSError as error:
            status.send(json.dumps({"error": str(error)}).encode())
            pid = -1
        if pid == 0:  # the child: nothing of the server's stays open in it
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
    return None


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


def adopt(request: dict, fds: list[int], keep: Sequence[int] = ()) -> list[int]:
    """In the forked child: a session of its own, standard input from ``/dev/null``
    (the server's), standard output and error into the output pipe, each of the other
    ``fds`` at the number ``request["fds"]`` gives it, ``request``'s working directory and
    environment, and no other descriptor but ``keep``'s, which move above all of these:
    returns their new numbers."""
    import fcntl  # here: Windows has none, and imports this module too

    os.setsid()
    output, passed = fds[0], fds[1:]
    held = {output, *passed, *keep}
    for name in os.listdir("/proc/self/fd"):
        fd = int(name)
        if fd > 2 and fd not in held:
            with contextlib.suppress(OSError):
                os.close(fd)
    floor = max([*request["fds"], *held, 2]) + 1
    moved = [fcntl.fcntl(fd, fcntl.F_DUPFD, floor) for fd in [output, *passed, *keep]]
    for fd in held:
        os.close(fd)
    os.dup2(moved[0], 1)
    os.dup2(moved[0], 2)
    for fd, target in zip(moved[1 : 1 + len(passed)], request["fds"], strict=True):
        os.dup2(fd, target)
    for fd in moved[: 1 + len(passed)]:
        os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    return moved[1 + len(passed) :]


def top_imports(path: Path) -> list[tuple[str, list[str]]]:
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


def preload(sources: Sequence[Path], refused: tuple[str, ...] = REFUSED) -> list[str]:
    """In a server: import what each file of ``sources`` imports at its top level (read, not
    run), but no module whose name starts with one of ``refused``; :class:`ImportError` where
    one of those was imported all the same. Then numba's passes run once where they were
    imported (what a grading session's start does first). Returns the modules imported."""
    done = []
    for source in sources:
        for module, names in top_imports(Path(source)):
            if module.startswith(refused):
                continue
            # ``from labkit import reactive`` after ``import labkit`` imports a module more
            __import__(module, fromlist=names)
            done += [
                name
                for name in (module, *(f"{module}.{n}" for n in names))
                if name in sys.modules and name not in done
            ]
    loaded = [name for name in sys.modules if name.startswith(refused)]
    if loaded:
        raise ImportError(f"the preload imported {', '.join(sorted(loaded))}")
    if "labkit.geometry.compiled" in sys.modules:
        sys.modules["labkit.geometry.compiled"].warm_up()
    return done

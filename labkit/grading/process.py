"""Child processes of the grader: started in a session of their own, output drained into a
bounded tail, killed with everything they started.

Both the pytest runs of :mod:`labkit.grading.runner` and the student workers of
:mod:`labkit.grading.isolation` are :class:`Child` processes.
"""

from __future__ import annotations

import collections
import os
import signal
import subprocess
import threading
from collections.abc import Sequence

__all__ = ["Child", "isolation_enabled"]


def isolation_enabled() -> bool:
    """Whether submissions run in a student worker: on POSIX systems, unless
    ``LABKIT_ISOLATION=0`` (Windows lacks what the worker needs: inherited pipes, process
    groups, resource limits)."""
    return os.name == "posix" and os.environ.get("LABKIT_ISOLATION", "1").strip() != "0"


class Child:
    """A process whose stdout and stderr are drained into a tail of at most ``tail`` bytes.

    ``total`` counts every byte read, so :meth:`output` can return only what came after
    a mark. On POSIX the child leads a session of its own and :meth:`kill_group` kills it
    with everything it started. With a ``server`` (:class:`~labkit.grading.forkserver.ForkServer`)
    that accepts the command, the child is forked from it instead of started fresh (with
    ``fresh=False``, only forked: :class:`OSError` where the server cannot).
    """

    def __init__(
        self,
        command: list[str],
        *,
        cwd,
        env: dict[str, str],
        tail: int,
        pass_fds: Sequence[int] = (),
        server=None,
        fresh: bool = True,
        **popen,
    ):
        self.limit = tail
        self.tail: collections.deque[bytes] = collections.deque()
        self._size = 0
        #: bytes of output read so far
        self.total = 0
        if os.name == "posix":
            group = {"start_new_session": True}
        else:
            group = {"creationflags": getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)}
        self.proc = None
        if server is not None and server.accepts(command, cwd, env):
            try:  # forked from a server that has done the imports (labkit.grading.forkserver)
                self.proc = server.spawn(command, cwd, env, pass_fds, **popen)
            except OSError:
                if not fresh:
                    raise
                self.proc = None
        elif not fresh:
            raise OSError("the server does not start this command")
        if self.proc is None:
            self.proc = subprocess.Popen(
                command,
                cwd=cwd,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                pass_fds=tuple(pass_fds),
                **group,
                **popen,
            )
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def _drain(self) -> None:
        for chunk in iter(lambda: self.proc.stdout.read1(65536), b""):
            self.tail.append(chunk)
            self._size += len(chunk)
            self.total += len(chunk)
            while self._size > self.limit and len(self.tail) > 1:
                self._size -= len(self.tail.popleft())

    def output(self, since: int = 0) -> str:
        """The tail of the output (only what came after byte ``since``)."""
        if self.total <= since:
            return ""
        data = b"".join(self.tail)[-self.limit :]
        return data[-(self.total - since) :].decode(errors="replace")

    def kill_group(self) -> None:
        """Kill the child and, on POSIX, everything in its session (idempotent)."""
        try:
            if hasattr(os, "killpg"):
                os.killpg(self.proc.pid, signal.SIGKILL)
            elif self.proc.poll() is None:
                self.proc.kill()
        except (ProcessLookupError, PermissionError):
            pass

    def finish(self, timeout: float | None = None) -> int:
        """Wait for the exit (killing it after ``timeout`` s), kill what it left behind, and
        return the exit code."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill_group()
            code = self.proc.wait()
        self.kill_group()
        self._reader.join(timeout=5)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        return code

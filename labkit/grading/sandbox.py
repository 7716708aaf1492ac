"""The student worker's sandbox: its private folders, its user, and the process itself.

:class:`Staging` copies ``labkit/``, ``models/`` and the submission's ``.py``
files into a temporary folder of their own; :class:`WorkerProcess` starts
``python -I -S`` there with a scrubbed environment (see
:mod:`labkit.grading.worker` for what runs inside), two pipes and a bounded tail
of its output, and kills it with everything it started.
"""

from __future__ import annotations

import ctypes
import functools
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from labkit.grading import wire
from labkit.grading.process import Child

__all__ = [
    "DEFAULT_MEMORY_LIMIT",
    "FILE_SIZE_LIMIT",
    "MAX_CALLBACKS",
    "OUTPUT_TAIL",
    "Staging",
    "WorkerProcess",
    "protect_process",
    "release_core",
    "site_folders",
    "worker_environment",
    "worker_user",
]

#: default address-space limit of a worker (bytes)
DEFAULT_MEMORY_LIMIT = 4 * 2**30
#: largest file a worker may write (bytes)
FILE_SIZE_LIMIT = 64 * 2**20
#: how much of a worker's output is kept
OUTPUT_TAIL = 16_000
#: how many of the grader's functions a worker may hold before the numbering starts again
MAX_CALLBACKS = 10_000
#: environment variables a worker inherits (everything else is dropped)
_KEEP_ENV = ("PATH", "LANG", "LC_ALL", "TZ", "MUJOCO_GL", "LABKIT_MODELS")


def site_folders() -> list[str]:
    found = []
    for entry in sys.path:
        if not entry or not ("site-packages" in entry or "dist-packages" in entry):
            continue
        path = Path(entry)
        if path.is_dir() and not (path / "solutions").exists() and str(path) not in found:
            found.append(str(path))
    return found


def _copy_sources(source: Path, target: Path) -> None:
    # __pycache__ comes along for numba's cache of labkit's compiled passes (*.nbi, *.nbc:
    # valid in the copy, whose sources keep their times), so the worker loads them in a
    # second instead of compiling them for ten; Python's own *.pyc stay behind
    shutil.copytree(source, target, ignore=shutil.ignore_patterns("*.pyc"), symlinks=False)


@dataclass
class Staging:
    """The worker's private folders: ``lib/`` (copies of labkit and models), ``submission/``
    (a copy of the submission's ``.py`` files) and ``home/`` (its working directory)."""

    base: Path
    lib: Path
    submission: Path
    home: Path

    @classmethod
    def create(
        cls, root: Path, source: Path | None, *, library: bool = True, for_worker_user: bool = True
    ) -> Staging:
        """Copy ``source``'s ``.py`` files (none where ``source`` is None) and, with
        ``library``, labkit and the models (a worker forked from a template has them
        already). With ``for_worker_user`` the worker's user (:func:`worker_user`) may read
        all of it and write ``home/`` (and numba's ``__pycache__``)."""
        base = Path(tempfile.mkdtemp(prefix="labkit-worker-"))
        lib, submission, home = base / "lib", base / "submission", base / "home"
        if library:
            # where the graded tests brought in the compiled passes, they run here first
            # (compiled, or loaded from numba's cache), so that the copy holds the cache and
            # the worker never compiles; the warm-up's tests never import them, and its first
            # check in a fresh release took 22 s with the compiling, 3 s without
            compiled = sys.modules.get("labkit.geometry.compiled")
            if compiled is not None:
                compiled.warm_up()
            _copy_sources(root / "labkit", lib / "labkit")
            models = Path(os.environ.get("LABKIT_MODELS", root / "models"))
            _copy_sources(models.resolve(), lib / "models")  # ~100 KB; readable by any worker user
        submission.mkdir()
        home.mkdir()
        files = sorted(source.glob("*.py")) if source is not None and source.is_dir() else []
        for path in files:
            if path.is_file() and path.stat().st_size <= 2**20:
                shutil.copyfile(path, submission / path.name)
        user = worker_user() if for_worker_user else None
        if user is not None or not for_worker_user:  # a template's: any worker may read it
            for path in [base, *base.rglob("*")]:
                os.chmod(path, 0o755 if path.is_dir() else 0o644)
        if user is not None:  # the worker runs as another user: let it write home/ too
            os.chown(home, *user)
            # numba loads a cache only from a folder it could write to: the worker's own
            # __pycache__ folders (the cached files in them stay the grader's, read-only)
            for cache in lib.rglob("__pycache__"):
                os.chown(cache, *user)
        return cls(base, lib, submission, home)

    def remove(self) -> None:
        shutil.rmtree(self.base, ignore_errors=True)


@functools.lru_cache(maxsize=1)
def worker_user() -> tuple[int, int] | None:
    """``(uid, gid)`` the worker runs as: ``LABKIT_WORKER_USER`` (a user name), when this
    process is root and that user can run this Python; else None (the same user)."""
    name = os.environ.get("LABKIT_WORKER_USER", "").strip()
    if not name or not hasattr(os, "geteuid") or os.geteuid() != 0:
        return None
    try:
        import pwd

        entry = pwd.getpwnam(name)
        # the worker's own path: with -S the site folders are not on it unless passed
        probe = f"import sys; sys.path[:0] = {site_folders()!r}; import numpy"
        subprocess.run(
            [sys.executable, "-I", "-S", "-c", probe],
            user=entry.pw_uid,
            group=entry.pw_gid,
            extra_groups=[],
            cwd="/",
            env={"PATH": os.environ.get("PATH", "")},
            capture_output=True,
            check=True,
            timeout=60,
        )
    except (KeyError, ImportError, OSError, subprocess.SubprocessError):
        return None
    return entry.pw_uid, entry.pw_gid


def protect_process() -> None:
    """Make this process non-dumpable (Linux): a same-user process such as the
    worker can then not read its memory, open its file descriptors or ptrace it."""
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(4, 0, 0, 0, 0)  # PR_SET_DUMPABLE = 4
    except (OSError, AttributeError):
        pass


@functools.lru_cache(maxsize=1)
def _current_cpu():
    """``sched_getcpu`` (Linux, glibc), or None where there is none."""
    if not (sys.platform.startswith("linux") and hasattr(os, "sched_setaffinity")):
        return None
    try:
        function = ctypes.CDLL(None, use_errno=True).sched_getcpu
    except (OSError, AttributeError):
        return None
    function.restype = ctypes.c_int
    return function


#: how long (s) the grader and its worker stay on one core before the scheduler may move them
SHARED_CORE_PERIOD = 0.2
#: how long (s) they then run on any core, for the scheduler to spread the load again
FREE_CORE_PERIOD = 0.01
#: a call that has not answered within this long (s) lets its worker run on any core again
SHARED_CORE_LIMIT = 0.005
#: the cores this process may run on (taken at import, before any hold)
_ALL_CORES = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else set()
#: this process's hold on one core: the core (None: any), since when, freed when
_held = {"core": None, "since": 0.0, "freed": -1.0}


def _set_cores(pid: int, cores) -> bool:
    try:
        os.sched_setaffinity(pid, cores)
    except OSError:
        return False
    return True


def release_core() -> None:
    """Let this process run on any core again (a grading session's end: see
    :meth:`WorkerProcess.share_core`)."""
    if _held["core"] is not None:
        _set_cores(0, _ALL_CORES)
        _held.update(core=None, freed=time.monotonic())


def worker_environment(home: Path) -> dict[str, str]:
    """A worker's environment: the few variables of :data:`_KEEP_ENV`, its own ``HOME`` and
    ``TMPDIR``, one thread per numeric library, and a fixed hash seed."""
    env = {k: os.environ[k] for k in _KEEP_ENV if k in os.environ}
    env.update(
        HOME=str(home),
        TMPDIR=str(home),
        PYTHONHASHSEED="0",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        MPLBACKEND="Agg",
        LABKIT_WORKER="1",
    )
    env.setdefault("MUJOCO_GL", "disabled")
    return env


# ---------------------------------------------------------------- worker
class WorkerProcess:
    """One worker process, its two pipes and the tail of its output."""

    def __init__(self, staging: Staging, displays: dict[str, str], memory: int, template=None):
        """Start the worker, forked from ``template`` (a
        :class:`~labkit.grading.template.Template`: :class:`OSError` where it cannot) or
        started fresh."""
        self.memory = memory
        requests_read, self.requests = os.pipe()
        self.replies, replies_write = os.pipe()
        config = {
            "path": [str(staging.lib), *site_folders()],
            "submission": str(staging.submission),
            "displays": displays,
            "fds": [requests_read, replies_write],
            "memory": memory,
            "file_size": FILE_SIZE_LIMIT,
            "parent": os.getpid(),
        }
        env = worker_environment(staging.home)
        user = {}
        if worker_user() is not None:
            uid, gid = worker_user()
            user = {"user": uid, "group": gid, "extra_groups": []}
        from labkit.grading.worker import BOOT

        try:
            self.child = Child(
                [sys.executable, "-I", "-S", "-c", BOOT, json.dumps(config)],
                cwd=staging.home,
                env=env,
                tail=OUTPUT_TAIL,
                pass_fds=(requests_read, replies_write),
                server=template,
                fresh=template is None,
                **user,
            )
        except OSError:
            os.close(self.requests)
            os.close(self.replies)
            raise
        finally:
            os.close(requests_read)
            os.close(replies_write)
        self.proc = self.child.proc
        self.reader = wire.FrameReader(self.replies)
        self.ready = False
        self.home = staging.home
        self.dead = False
        #: robot tokens this worker holds a copy of → ids of the extra attributes it was sent
        self.robots: dict[int, dict[str, int]] = {}
        #: the state each robot was last sent with
        self.states: dict[int, dict] = {}
        #: tokens of the send-once objects this worker holds
        self.once: set[int] = set()
        #: tokens of robots (and send-once objects) that no longer exist here (the worker is
        #: told with the next request)
        self.forgotten: list[int] = []
        #: the grader's functions this worker may call back, by number (kept alive here)
        self.callbacks: list = []
        self._callback_ids: dict[int, int] = {}
        #: counts the times the numbers were given anew (a number held before then is stale)
        self.callback_generation = 0
        #: the core the worker is held to (None: any core; see share_core)
        self._core: int | None = None

    @property
    def total(self) -> int:
        """Bytes of output read so far."""
        return self.child.total

    def callback_id(self, function) -> int:
        """The number by which the worker calls ``function`` back."""
        ident = self._callback_ids.get(id(function))
        if ident is None or self.callbacks[ident] is not function:
            if len(self.callbacks) >= MAX_CALLBACKS:  # old numbers stop working
                self.callbacks.clear()
                self._callback_ids.clear()
                self.callback_generation += 1
                self.robots.clear()
                self.states.clear()
                self.once.clear()  # a copy sent before may hold a stale number
            ident = len(self.callbacks)
            self.callbacks.append(function)
            self._callback_ids[id(function)] = ident
        return ident

    def output(self, since: int = 0) -> str:
        """The tail of what the worker printed (only what came after byte ``since``)."""
        return self.child.output(since)

    def send(self, payload: bytes) -> None:
        wire.write_pickled(self.requests, payload)

    def share_core(self) -> None:
        """Before a request: run the grader and the worker on one core. The grader waits while
        the worker answers, so the two take turns, and a pipe's wake-up on the same core takes
        7–9 µs against 47–63 µs across cores (measured on the 2-core CI machine, where a call
        with six callbacks then took 432 µs instead of 713–1012). The hold lasts
        :data:`SHARED_CORE_PERIOD`; then both run on any core for :data:`FREE_CORE_PERIOD`,
        so that the scheduler can move them where the load is lowest before the next hold
        (two graders held to one core part again). Linux only; elsewhere nothing happens."""
        getcpu = _current_cpu()
        if getcpu is None or self.dead:
            return
        now = time.monotonic()
        if _held["core"] is not None and now - _held["since"] >= SHARED_CORE_PERIOD:
            _set_cores(0, _ALL_CORES)
            _held.update(core=None, freed=now)
        if _held["core"] is None:
            if now - _held["freed"] < FREE_CORE_PERIOD:
                if self._core is not None and _set_cores(self.proc.pid, _ALL_CORES):
                    self._core = None
                return
            core = getcpu()
            if core < 0 or not _set_cores(0, {core}):
                return
            _held.update(core=core, since=now)
        if self._core != _held["core"] and _set_cores(self.proc.pid, {_held["core"]}):
            self._core = _held["core"]

    def wait_answer(self) -> None:
        """After a request: wait up to :data:`SHARED_CORE_LIMIT` for the answer; past that, the
        worker may run on any core (a long computation is not kept to one)."""
        if self._core is None or self.reader.pending():
            return
        ready, _, _ = select.select([self.replies], [], [], SHARED_CORE_LIMIT)
        if not ready and _set_cores(self.proc.pid, _ALL_CORES):
            self._core = None

    def receive(self) -> tuple[dict, list[bytes]]:
        if not self.ready:
            header, _ = wire.read_message(self.reader)
            if header.get("kind") != "ready":
                raise wire.WireError("the worker did not start properly")
            self.ready = True
        return wire.read_message(self.reader)

    def stack(self, wait: float = 1.0) -> str:
        """The worker's Python stack now (faulthandler's text, most recent call first), or ''
        when it cannot say: asked with ``SIGUSR1``, read once the file stops growing."""
        from labkit.grading.worker import STACK_FILE

        path = self.home / STACK_FILE
        try:
            self.proc.send_signal(signal.SIGUSR1)
        except (OSError, ValueError):
            return ""
        text, deadline = "", time.monotonic() + wait
        while time.monotonic() < deadline:
            time.sleep(0.02)
            try:
                now = path.read_text(errors="replace")
            except OSError:
                continue
            if now and now == text:
                return now
            text = now
        return text

    def kill(self) -> None:
        """Kill the worker and everything it started (idempotent, safe in a signal storm)."""
        self.dead = True
        self.child.kill_group()

    def close(self) -> int:
        """Stop the worker (killing it if needed); its exit code."""
        self.kill()
        code = self.child.finish()
        for fd in (self.requests, self.replies):
            try:
                os.close(fd)
            except OSError:
                pass
        return code

    def exit_code(self) -> int:
        """Wait briefly for a worker that closed its pipe, then kill it."""
        try:
            code = self.proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            self.kill()
            code = self.proc.wait()
        self.dead = True
        return code

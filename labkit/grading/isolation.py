"""Run a submission in a worker process; the grader only ever holds proxies of it.

While grading, ``labkit.exercise(topic)`` in the graded tests returns a
:class:`ProxyModule`: its functions forward every call to a **student worker**
(:mod:`labkit.grading.worker`), a separate Python process that alone imports
the submission. So the grader process (pytest, the plugin, the test code)
never runs a line of student code, and nothing the submission does —
monkeypatching pytest or labkit, writing files, exiting, crashing, hogging
memory, flooding its output — can touch how the grader scores.

- **Arguments** travel to the worker by pickle. Functions (lambdas, closures,
  bound methods) are not sent: the worker gets a stub that calls back into
  the grader. Robots (``FrankaArm``, ``Quadruped``) are sent once per worker
  and from then on only as their state (``labkit._robot_pickle``), so a call
  with an arm costs well under a millisecond.
- **Results** come back in the safe encoding of :mod:`labkit.grading.wire`
  (plain values and numeric arrays, never pickle). So do side effects on the
  arguments: the new contents of array arguments changed in place and the new
  state of robot arguments are applied to the grader's own objects, so a test
  gives the same verdict isolated and in-process. (Changes inside lists,
  dicts or other objects passed in do not come back.)
- **Random numbers**: before each test the worker's global generators
  (numpy's legacy one, ``random``) are seeded from the test's name, as the
  plugin does in-process, so the same submission always gets the same score.
- **Exceptions** come back as their type name, message and line in the
  submission, and are raised again as a :class:`~labkit.grading.feedback.StudentException`.
- **Limits**: the worker has a memory limit (``RLIMIT_AS``, default
  :data:`DEFAULT_MEMORY_LIMIT`, ``LABKIT_MEMORY_LIMIT_MB``), a file-size limit,
  a scrubbed environment, a working directory of its own and a ``sys.path``
  without the repository root. The plugin's time limit interrupts the grader
  while it waits; the worker is then killed (with everything it started) and
  a fresh one is started for the next test. A worker that dies costs the
  running test: "the Python process died while running this test: …".
- **Signatures**: the functions of ``exercises/<topic>.py`` (read with
  ``ast``, never imported) are the interface; a missing function or one whose
  parameters differ gets a clear message when a test uses it.
"""

from __future__ import annotations

import atexit
import builtins
import collections
import ctypes
import functools
import io
import os
import pickle
import shutil
import signal
import subprocess
import sys
import sysconfig
import tempfile
import threading
import types
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from labkit import _robot_pickle
from labkit.arm import FrankaArm
from labkit.grading import wire
from labkit.grading.feedback import StudentException, describe_exit
from labkit.grading.interface import expected_interface, format_parameters, signature_problem
from labkit.quadruped import Quadruped
from labkit.submission import ROOT, GraderInterrupt, SubmissionError, topics

__all__ = [
    "DEFAULT_MEMORY_LIMIT",
    "MissingFunction",
    "ProxyModule",
    "RemoteObject",
    "Session",
    "WorkerDied",
    "protect_process",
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


class WorkerDied(SubmissionError):
    """The worker process ended while it ran the submission's code."""


class MissingFunction(SubmissionError):
    """The submission lacks a function of the exercise's interface."""


# ----------------------------------------------------------- exceptions
_exception_types: dict[str, type] = {}


def _student_exception(fields: dict, memory_limit: str) -> StudentException:
    name = str(fields.get("type") or "Exception")[:100]
    message = str(fields.get("message") or "")
    cls = StudentException
    base = getattr(builtins, name, None) if fields.get("builtin") is True else None
    if isinstance(base, type) and issubclass(base, Exception) and base is not Exception:
        cls = _exception_types.get(name)
        if cls is None:
            cls = _exception_types[name] = type(
                name, (StudentException, base), {"__module__": "student"}
            )
    try:
        error = cls(message)
    except Exception:  # a built-in type with a constructor of its own (UnicodeDecodeError)
        error = StudentException(message)
    error.remote_type = name
    where = fields.get("where")
    if (
        isinstance(where, list)
        and len(where) == 2
        and isinstance(where[0], str)
        and type(where[1]) is int
    ):
        error.where = (where[0][:200], where[1])
    error.memory_limit = memory_limit
    return error


# --------------------------------------------------------------- staging
def _site_folders() -> list[str]:
    found = []
    for entry in sys.path:
        if not entry or not ("site-packages" in entry or "dist-packages" in entry):
            continue
        path = Path(entry)
        if path.is_dir() and not (path / "solutions").exists() and str(path) not in found:
            found.append(str(path))
    return found


def _copy_sources(source: Path, target: Path) -> None:
    shutil.copytree(
        source, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"), symlinks=False
    )


@dataclass
class _Staging:
    """The worker's private folders: ``lib/`` (copies of labkit and models), ``submission/``
    (a copy of the submission's ``.py`` files) and ``home/`` (its working directory)."""

    base: Path
    lib: Path
    submission: Path
    home: Path

    @classmethod
    def create(cls, root: Path, source: Path) -> _Staging:
        base = Path(tempfile.mkdtemp(prefix="labkit-worker-"))
        lib, submission, home = base / "lib", base / "submission", base / "home"
        _copy_sources(root / "labkit", lib / "labkit")
        models = Path(os.environ.get("LABKIT_MODELS", root / "models"))
        _copy_sources(models.resolve(), lib / "models")  # ~100 KB; readable by any worker user
        submission.mkdir()
        home.mkdir()
        for path in sorted(source.glob("*.py")) if source.is_dir() else []:
            if path.is_file() and path.stat().st_size <= 2**20:
                shutil.copyfile(path, submission / path.name)
        user = worker_user()
        if user is not None:  # the worker runs as another user: let it read, and write home/
            for path in [base, *base.rglob("*")]:
                os.chmod(path, 0o755 if path.is_dir() else 0o644)
            os.chown(home, *user)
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
        subprocess.run(
            [sys.executable, "-I", "-S", "-c", "import numpy"],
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


# ---------------------------------------------------------------- worker
class _Worker:
    """One worker process, its two pipes and the tail of its output."""

    def __init__(self, staging: _Staging, displays: dict[str, str], memory: int):
        self.memory = memory
        requests_read, self.requests = os.pipe()
        self.replies, replies_write = os.pipe()
        config = {
            "path": [str(staging.lib), *_site_folders()],
            "submission": str(staging.submission),
            "displays": displays,
            "fds": [requests_read, replies_write],
            "memory": memory,
            "file_size": FILE_SIZE_LIMIT,
            "parent": os.getpid(),
        }
        env = {k: os.environ[k] for k in _KEEP_ENV if k in os.environ}
        env.update(
            HOME=str(staging.home),
            TMPDIR=str(staging.home),
            PYTHONHASHSEED="0",
            OMP_NUM_THREADS="1",
            OPENBLAS_NUM_THREADS="1",
            MKL_NUM_THREADS="1",
            MPLBACKEND="Agg",
            LABKIT_WORKER="1",
        )
        env.setdefault("MUJOCO_GL", "disabled")
        user = {}
        if worker_user() is not None:
            uid, gid = worker_user()
            user = {"user": uid, "group": gid, "extra_groups": []}
        from labkit.grading.worker import BOOT

        self.tail: collections.deque[bytes] = collections.deque()
        self._size = 0
        #: bytes of output read so far
        self.total = 0
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-I", "-S", "-c", BOOT, _json(config)],
                cwd=staging.home,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                pass_fds=(requests_read, replies_write),
                start_new_session=True,
                **user,
            )
        finally:
            os.close(requests_read)
            os.close(replies_write)
        self.reader = wire.FrameReader(self.replies)
        self.ready = False
        self.dead = False
        #: robot tokens this worker holds a copy of → ids of the extra attributes it was sent
        self.robots: dict[int, dict[str, int]] = {}
        #: the state each robot was last sent with
        self.states: dict[int, dict] = {}
        #: tokens of robots that no longer exist here (the worker is told with the next request)
        self.forgotten: list[int] = []
        #: the grader's functions this worker may call back, by number (kept alive here)
        self.callbacks: list = []
        self._callback_ids: dict[int, int] = {}
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def callback_id(self, function) -> int:
        """The number by which the worker calls ``function`` back."""
        ident = self._callback_ids.get(id(function))
        if ident is None or self.callbacks[ident] is not function:
            if len(self.callbacks) >= MAX_CALLBACKS:  # old numbers stop working
                self.callbacks.clear()
                self._callback_ids.clear()
                self.robots.clear()
                self.states.clear()
            ident = len(self.callbacks)
            self.callbacks.append(function)
            self._callback_ids[id(function)] = ident
        return ident

    def _drain(self) -> None:
        for chunk in iter(lambda: self.proc.stdout.read1(65536), b""):
            self.tail.append(chunk)
            self._size += len(chunk)
            self.total += len(chunk)
            while self._size > OUTPUT_TAIL and len(self.tail) > 1:
                self._size -= len(self.tail.popleft())

    def output(self, since: int = 0) -> str:
        """The tail of what the worker printed (only what came after byte ``since``)."""
        data = b"".join(self.tail)[-OUTPUT_TAIL:]
        return (
            data[-max(0, self.total - since) :].decode(errors="replace")
            if self.total > since
            else ""
        )

    def send(self, payload: bytes) -> None:
        wire.write_pickled(self.requests, payload)

    def receive(self) -> tuple[dict, list[bytes]]:
        if not self.ready:
            header, _ = wire.read_message(self.reader)
            if header.get("kind") != "ready":
                raise wire.WireError("the worker did not start properly")
            self.ready = True
        return wire.read_message(self.reader)

    def kill(self) -> None:
        """Kill the worker and everything it started (idempotent, safe in a signal storm)."""
        self.dead = True
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass

    def close(self) -> int:
        """Stop the worker (killing it if needed); its exit code."""
        self.kill()
        code = self.proc.wait()
        for fd in (self.requests, self.replies):
            try:
                os.close(fd)
            except OSError:
                pass
        self._reader.join(timeout=2)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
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


def _json(value) -> str:
    import json

    return json.dumps(value)


# ----------------------------------------------------------------- calls
@functools.lru_cache(maxsize=4096)
def _importable_module(name: str) -> bool:
    """Whether the worker can import module ``name`` too (labkit, the standard library, packages)."""
    if name.partition(".")[0] in ("labkit", "builtins"):
        return True
    module = sys.modules.get(name)
    path = getattr(module, "__file__", None)
    if module is None or path is None:
        return module is not None  # a built-in module
    path = os.path.realpath(path)
    prefixes = [
        sysconfig.get_paths()["stdlib"],
        sysconfig.get_paths()["platstdlib"],
        *_site_folders(),
    ]
    return any(path.startswith(os.path.realpath(p) + os.sep) for p in prefixes)


def _forwarded(obj) -> bool:
    """Whether ``obj`` stays in the grader and is called back: the test's own functions,
    lambdas, closures, bound methods and partials (library functions are sent by name)."""
    if isinstance(obj, types.FunctionType):
        return "<" in obj.__qualname__ or not _importable_module(obj.__module__)
    if isinstance(obj, types.MethodType | functools.partial):
        return True
    return isinstance(obj, types.BuiltinMethodType) and not isinstance(
        getattr(obj, "__self__", None), types.ModuleType | type(None)
    )


def _kind(cls: type) -> str:
    if getattr(cls, "_compact_pickle", False) is True:
        return "robot"
    if issubclass(cls, RemoteObject):
        return "remote"
    if (
        issubclass(cls, types.FunctionType | types.MethodType | functools.partial)
        or cls is types.BuiltinMethodType
    ):
        return "function"
    return "plain"


#: argument types that take the fast way (:meth:`_Call.dumps_call`)
_SIMPLE: dict[type, str] = {
    t: "plain" for t in (type(None), bool, int, float, str, bytes, np.ndarray, np.float64, np.int64)
}
_SIMPLE.update({t: "robot" for t in (FrankaArm, Quadruped)})


def _container_kind(value, depth: int = 0) -> str | None:
    """ "plain" for a short list, tuple or dict of plain values (the fast way), else None."""
    if depth > 2:
        return None
    if type(value) in (list, tuple) and len(value) <= 64:
        items = value
    elif type(value) is dict and len(value) <= 64 and all(type(k) is str for k in value):
        items = value.values()
    else:
        return None
    for item in items:
        if _SIMPLE.get(type(item)) != "plain" and _container_kind(item, depth + 1) is None:
            return None
    return "plain"


#: type → how the pickler treats its instances: "plain", "robot" or "function" (decided per object)
_kinds: dict[type, str] = {}


class _Pickler(pickle.Pickler):
    """Pickles arguments; functions become callbacks and robots cache tokens."""

    def __init__(self, buffer: io.BytesIO, call: _Call):
        super().__init__(buffer, protocol=pickle.HIGHEST_PROTOCOL)
        self.call = call

    def persistent_id(self, obj):
        kind = _kinds.get(type(obj))
        if kind is None:
            kind = _kinds[type(obj)] = _kind(type(obj))
        if kind == "plain":
            return None
        if kind == "robot":
            return self.call.robot(obj)
        if kind == "remote":
            return ("object", obj._check(self.call.worker))
        if _forwarded(obj):
            return ("callback", self.call.worker.callback_id(obj))
        return None


_robot_tokens: weakref.WeakKeyDictionary[Any, int] = weakref.WeakKeyDictionary()
_next_token = iter(range(1, 2**62))


def _token(robot) -> int:
    """A number that stands for ``robot`` as long as it lives (the worker's cache key)."""
    token = _robot_tokens.get(robot)
    if token is None:
        token = _robot_tokens[robot] = next(_next_token)
    return token


class _Call:
    """One call into the worker: the callbacks it may use and the robots it sends."""

    def __init__(self, worker: _Worker):
        self.worker = worker
        self.callback_error: BaseException | None = None
        #: whether a robot's extra attributes must be sent (they need the full pickler)
        self.extras_sent = False

    def dumps(self, value) -> bytes:
        buffer = io.BytesIO()
        _Pickler(buffer, self).dump(value)
        return buffer.getvalue()

    def dumps_call(self, topic: str, name: str, args: tuple, kwargs: dict) -> bytes:
        """The call request; with only arrays, numbers, strings and robots as arguments, the
        fast way (the C pickler, robots swapped for their references)."""
        kinds = [_SIMPLE.get(type(v)) or _container_kind(v) for v in (*args, *kwargs.values())]
        if None in kinds:
            return self.dumps(("call", topic, name, args, kwargs))
        if "robot" not in kinds:
            return pickle.dumps(
                ("fastcall", topic, name, wire.pack_arrays(args), wire.pack_arrays(kwargs), []),
                pickle.HIGHEST_PROTOCOL,
            )
        original_args, original_kwargs = args, kwargs
        robots = []
        marked, states = dict(self.worker.robots), dict(self.worker.states)
        args = list(args)
        for index, value in enumerate(args):
            if _SIMPLE.get(type(value)) == "robot":
                args[index] = self.robot(value)
                robots.append(index)
        kwargs = dict(kwargs)
        for key, value in kwargs.items():
            if _SIMPLE.get(type(value)) == "robot":
                kwargs[key] = self.robot(value)
                robots.append(key)
        if self.extras_sent:  # functions among the extras: the full pickler
            self.worker.robots.clear()
            self.worker.robots.update(marked)
            self.worker.states.clear()
            self.worker.states.update(states)
            self.extras_sent = False
            return self.dumps(("call", topic, name, original_args, original_kwargs))
        return pickle.dumps(
            (
                "fastcall",
                topic,
                name,
                wire.pack_arrays(tuple(args)),
                wire.pack_arrays(kwargs),
                robots,
            ),
            pickle.HIGHEST_PROTOCOL,
        )

    def robot(self, robot) -> tuple:
        """The persistent id of ``robot``: its token, how to build it (the first time), its
        state, and its extra attributes when they changed since they were last sent."""
        token = _token(robot)
        build = None
        sent = self.worker.robots.get(token)
        if sent is None:
            recipe = getattr(robot, "_recipe", None)
            build = (type(robot), recipe, None if recipe is not None else robot.model)
            weakref.finalize(robot, self.worker.forgotten.append, token)  # the worker drops it
        extras = _robot_pickle.extras(robot)
        signature = {k: id(v) for k, v in extras.items()}
        if sent is not None and sent == signature:
            extras = None
        else:
            self.extras_sent = self.extras_sent or bool(extras)
        self.worker.robots[token] = signature
        state = _robot_pickle.state(robot)
        if build is None and _robot_pickle.same_state(state, self.worker.states.get(token)):
            saved = None  # unchanged: the worker resets its copy to what it was sent last
        else:
            self.worker.states[token] = state
            saved = {**state, "vector": state["vector"].tobytes()}  # bytes pickle faster
        return ("robot", token, build, saved, extras)

    def answer_callback(self, header: dict, blobs: list[bytes]) -> None:
        ident = header.get("id")
        decoded = wire.decode_value(header.get("args"), blobs)
        callbacks = self.worker.callbacks
        if (
            type(ident) is not int
            or not 0 <= ident < len(callbacks)
            or not isinstance(decoded, list)
            or len(decoded) != 2
            or not isinstance(decoded[0], list)
            or not isinstance(decoded[1], dict)
            or not all(isinstance(k, str) for k in decoded[1])
        ):
            raise wire.WireError("a malformed callback request")
        try:
            value = callbacks[ident](*decoded[0], **decoded[1])
        except Exception as error:
            self.callback_error = error
            self.worker.send(pickle.dumps(("raise", type(error).__name__, str(error))))
            return
        self.worker.send(self.dumps(("return", value)))


# --------------------------------------------------------------- session
class Session:
    """The grader's side of isolation for one pytest run: one worker, proxies per topic."""

    def __init__(self, source: str, root: Path = ROOT, memory_limit: int | None = None):
        self.root = Path(root)
        self.source = source
        if source in ("solutions", "exercises"):
            self.folder = self.root / source
            self.prefix = f"{source}/"
        else:
            self.folder = Path(source).expanduser().resolve()
            self.prefix = ""
        self.memory = int(memory_limit or DEFAULT_MEMORY_LIMIT)
        self.staging: _Staging | None = None
        self.worker: _Worker | None = None
        self.proxies: dict[str, ProxyModule] = {}
        self.failed: dict[str, str] = {}  # topic → why it cannot be loaded (fails fast)
        #: the running test's seed, sent to the worker before its next request
        self._seed: int | None = None
        self._seed_sent = False
        atexit.register(self.close)

    def seed(self, value: int) -> None:
        """Seed the worker's global random generators with ``value`` before its next call
        (and again for a worker started later in the same test)."""
        self._seed, self._seed_sent = int(value), False

    @property
    def memory_text(self) -> str:
        return f"{self.memory / 2**30:g} GB"

    def display(self, topic: str) -> str:
        return f"{self.prefix}{topic}.py"

    # ------------------------------------------------------------ worker
    def start(self) -> None:
        """Start a worker if none is running (it imports numpy, MuJoCo and labkit at once)."""
        if self.worker is not None and not self.worker.dead:
            return
        if self.worker is not None:
            self.worker.close()
        if self.staging is None:
            self.staging = _Staging.create(self.root, self.folder)
        displays = {p.stem: self.display(p.stem) for p in self.staging.submission.glob("*.py")}
        self.worker = _Worker(self.staging, displays, self.memory)
        self._seed_sent = False
        for proxy in self.proxies.values():
            proxy._loaded = False

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
            self.worker = None
        if self.staging is not None:
            self.staging.remove()
            self.staging = None

    def mark(self) -> tuple[_Worker | None, int]:
        """Where the worker's output stands now (see :meth:`printed_since`)."""
        worker = self.worker
        return worker, worker.total if worker is not None else 0

    def printed_since(self, mark: tuple[_Worker | None, int], limit: int = 800) -> str:
        """What the submission printed since ``mark`` (its last ``limit`` characters)."""
        worker, since = mark
        parts = []
        if worker is not None:
            parts.append(worker.output(since))
        if self.worker is not None and self.worker is not worker:
            parts.append(self.worker.output(0))
        text = "".join(parts).strip()
        if len(text) > limit:
            text = "… " + text[-limit:]
        return text

    def _died(self, worker: _Worker) -> WorkerDied:
        code = worker.exit_code()
        error = WorkerDied(
            f"the Python process died while running this test: {describe_exit(code)}"
        )
        error.output = worker.output()
        return error

    def request(self, message: tuple) -> tuple[dict, list[bytes]]:
        """Send ``message`` and return the final answer, serving callbacks meanwhile."""
        self.start()
        worker = self.worker
        call = _Call(worker)
        try:
            if message[0] == "call":
                payload = call.dumps_call(*message[1:])
            else:
                payload = call.dumps(message)
        except (pickle.PicklingError, TypeError, AttributeError) as error:
            worker.robots.clear()  # what was marked as sent was not sent
            worker.states.clear()
            worker.kill()
            raise TypeError(
                f"the graded test passed an argument that cannot be sent to the student's process "
                f"({error}); pass arrays, plain values, labkit objects or functions"
            ) from None
        clean = False
        try:
            if worker.forgotten:
                tokens, worker.forgotten[:] = list(worker.forgotten), []
                for token in tokens:
                    worker.robots.pop(token, None)
                    worker.states.pop(token, None)
                worker.send(pickle.dumps(("forget", tokens)))
            if self._seed is not None and not self._seed_sent:
                worker.send(pickle.dumps(("seed", self._seed)))
                self._seed_sent = True
            worker.send(payload)
            while True:
                try:
                    header, blobs = worker.receive()
                except EOFError:
                    raise self._died(worker) from None
                if header.get("kind") == "callback":
                    call.answer_callback(header, blobs)
                    continue
                clean = True
                if header.get("kind") == "error" and call.callback_error is not None:
                    raise call.callback_error  # the grader's own check failed inside the call
                return header, blobs
        except (BrokenPipeError, ConnectionError):
            raise self._died(worker) from None
        except wire.WireError as error:
            raise SubmissionError(
                f"the process running your code sent a malformed answer ({error})"
            ) from None
        finally:
            if not clean:
                worker.kill()

    # ----------------------------------------------------------- modules
    def module(self, topic: str) -> ProxyModule:
        """The proxy of ``topic``, its module loaded in a live worker (``labkit.exercise``)."""
        valid = topics(self.root)
        if topic not in valid and not (self.folder / f"{topic}.py").is_file():
            raise ValueError(
                f"unknown topic {topic!r}; valid topics: {', '.join(valid) or 'none found'}"
            )
        if topic in self.failed:
            raise SubmissionError(self.failed[topic])
        path = self.folder / f"{topic}.py"
        if not path.is_file():
            where = self.folder if self.prefix == "" else self.root / self.prefix
            raise SubmissionError(
                f"the submission has no {self.display(topic)} (looked in {where})"
            )
        proxy = self.proxies.get(topic)
        if proxy is None:
            proxy = self.proxies[topic] = ProxyModule(self, topic, path)
        if not proxy._loaded or self.worker is None or self.worker.dead:
            self._load(proxy)
        return proxy

    def _load(self, proxy: ProxyModule) -> None:
        topic = proxy._topic
        try:
            header, blobs = self.request(("load", topic))
        except GraderInterrupt as error:
            self.failed[topic] = f"importing {self.display(topic)} did not finish: {error}"
            raise
        except WorkerDied as error:
            self.failed[topic] = (
                f"importing {self.display(topic)} ended the Python process ({str(error).rsplit(': ', 1)[-1]})"
            )
            raise SubmissionError(self.failed[topic]) from None
        if header.get("kind") == "load_error":
            self.failed[topic] = str(header.get("message") or "the import failed")[:4000]
            raise SubmissionError(self.failed[topic])
        if header.get("kind") != "loaded" or not isinstance(header.get("functions"), dict):
            raise SubmissionError("the process running your code sent a malformed answer")
        values = wire.decode_value(header.get("value"), blobs)
        proxy._install(header["functions"], values if isinstance(values, dict) else {})

    def call(self, topic: str, name: str, args: tuple, kwargs: dict):
        reply = self.request(("call", topic, name, args, kwargs))
        self._apply_effects(reply, args, kwargs)
        return self._answer(reply, name)

    def _apply_effects(self, reply: tuple[dict, list[bytes]], args: tuple, kwargs: dict) -> None:
        """Do to the grader's arguments what the call did to the worker's copies: new
        contents of the arrays it changed in place, new states of the robots it changed."""
        header, blobs = reply
        if "effects" not in header:
            return
        effects = wire.decode_value(header["effects"], blobs)
        if not isinstance(effects, list):
            raise wire.WireError("malformed argument effects")
        for entry in effects:
            if not isinstance(entry, list) or len(entry) < 3:
                raise wire.WireError("malformed argument effects")
            slot, kind = entry[0], entry[1]
            if type(slot) is int and 0 <= slot < len(args):
                target = args[slot]
            elif isinstance(slot, str) and slot in kwargs:
                target = kwargs[slot]
            else:
                raise wire.WireError("an argument effect on an argument that was not passed")
            if kind == "array" and type(target) is np.ndarray and target.flags.writeable:
                new = np.asarray(entry[2])
                if new.shape == target.shape and new.dtype.kind in "biufc":
                    target[...] = new
            elif kind == "robot" and _robot_pickle.is_robot(target) and len(entry) == 5:
                state = {
                    "vector": np.array(entry[2], dtype=float),
                    "time": float(entry[3]),
                    "timestep": float(entry[4]),
                }
                try:
                    _robot_pickle.apply_state(target, state)
                except ValueError:
                    raise wire.WireError("a robot state that does not fit the robot") from None
                if self.worker is not None:  # the worker's copy holds this state already
                    self.worker.states[_token(target)] = state

    def object_call(self, handle: RemoteObject, method: str | None, args: tuple, kwargs: dict):
        """Call ``handle`` (or its ``method``) in the worker."""
        ident = handle._check(self.worker)
        name = f"{handle._type}.{method}" if method else handle._type
        return self._answer(self.request(("objcall", ident, method, args, kwargs)), name)

    def object_get(self, handle: RemoteObject, name: str):
        """The attribute ``name`` of ``handle``'s object, from the worker."""
        ident = handle._check(self.worker)
        return self._answer(self.request(("objget", ident, name)), f"{handle._type}.{name}")

    def _handle(self, worker: _Worker, tree) -> RemoteObject:
        if (
            not isinstance(tree, dict)
            or type(tree.get("id")) is not int
            or not isinstance(tree.get("type"), str)
            or not isinstance(tree.get("methods"), list)
        ):
            raise wire.WireError("a malformed object handle")
        methods = frozenset(m for m in tree["methods"] if isinstance(m, str) and m.isidentifier())
        return RemoteObject(
            self, worker, tree["id"], tree["type"][:200], methods, tree.get("callable") is True
        )

    def _answer(self, reply: tuple[dict, list[bytes]], name: str):
        header, blobs = reply
        kind = header.get("kind")
        if kind == "result":
            worker = self.worker
            return wire.decode_value(
                header.get("value"), blobs, objects=lambda tree: self._handle(worker, tree)
            )
        if kind == "error":
            raise _student_exception(header, self.memory_text)
        if kind == "internal":
            raise RuntimeError(
                f"the student worker could not take the call ({header.get('type')}: "
                f"{str(header.get('message'))[:500]})"
            )
        if kind == "bad_return":
            raise SubmissionError(f"{name} returned {str(header.get('message'))[:500]}")
        raise SubmissionError("the process running your code sent a malformed answer")


class RemoteObject:
    """An object of the submission (an instance of its class, a function it returned) that
    stays in the worker: calling it or its methods runs there, and what they return comes
    back like any result. It equals only itself and is not an array."""

    def __init__(
        self,
        session: Session,
        worker: _Worker,
        ident: int,
        type_name: str,
        methods: frozenset[str],
        is_callable: bool,
    ):
        self._session, self._worker, self._ident = session, worker, ident
        self._type, self._methods, self._callable = type_name, methods, is_callable

    def _check(self, worker: _Worker | None) -> int:
        if worker is not self._worker or self._worker.dead:
            raise SubmissionError(
                f"the {self._type} object your code returned no longer exists: the process "
                "running your code was restarted (after a crash or a time limit)"
            )
        return self._ident

    def __call__(self, *args, **kwargs):
        if not self._callable:
            raise TypeError(f"the {self._type} object your code returned cannot be called")
        return self._session.object_call(self, None, args, kwargs)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        if name in self._methods:

            def method(*args, **kwargs):
                return self._session.object_call(self, name, args, kwargs)

            method.__name__ = name
            return method
        return self._session.object_get(self, name)

    def __repr__(self) -> str:
        return f"<{self._type} object in the student's process>"


class ProxyFunction:
    """A function of the submission, called in the worker."""

    def __init__(self, session: Session, topic: str, name: str, problem: str | None):
        self._session, self._topic, self.__name__ = session, topic, name
        self.__qualname__ = name
        self._problem = problem

    def __call__(self, *args, **kwargs):
        if self._problem is not None:
            raise SubmissionError(self._problem)
        return self._session.call(self._topic, self.__name__, args, kwargs)

    def __repr__(self) -> str:
        return f"<student function {self._topic}.{self.__name__}>"


class ProxyModule(types.ModuleType):
    """What ``labkit.exercise(topic)`` returns while grading: the submission's functions,
    run in the worker, and its plain constants (copies)."""

    def __init__(self, session: Session, topic: str, path: Path):
        super().__init__(f"_labkit_proxy_{topic}")
        self._session, self._topic = session, topic
        self._loaded = False
        self._names: set[str] = set()
        self.__file__ = str(path)

    def _install(self, functions: dict, values: dict) -> None:
        for name in self._names:
            self.__dict__.pop(name, None)
        expected = expected_interface(self._topic, self._session.root)
        self._names = set()
        for name, parameters in functions.items():
            if not isinstance(name, str) or not name.isidentifier():
                continue
            problem = signature_problem(name, expected.get(name), parameters)
            setattr(self, name, ProxyFunction(self._session, self._topic, name, problem))
            self._names.add(name)
        for name, value in values.items():
            if isinstance(name, str) and name.isidentifier() and name not in self._names:
                setattr(self, name, value)
                self._names.add(name)
        self._loaded = True

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        expected = expected_interface(self._topic, self._session.root)
        display = self._session.display(self._topic)
        if name in expected:
            raise MissingFunction(
                f"{display} has no function {name}: define {name}({format_parameters(expected[name])}) "
                "as in the exercise file"
            )
        raise AttributeError(f"{display} has no attribute {name!r}")

"""The student worker: the only process that imports and runs a submission's code.

Started by :mod:`labkit.grading.isolation` as ``python -I -S -c BOOT CONFIG``
with a scrubbed environment, its own working directory, no inherited file
descriptors but its two pipes, a memory limit (``RLIMIT_AS``) and a limit on
the size of files it writes. Its ``sys.path`` holds a private copy of
``labkit`` (with ``models/``) and the site-packages folders, never the
repository root, so ``solutions`` cannot be imported.

It answers requests (pickled, from the grader) one at a time:

- ``("load", topic)`` → ``loaded`` (the module's functions with their
  parameters, and its plain constants) or ``load_error`` (the message);
- ``("call", topic, name, args, kwargs)`` → ``result`` (the safely encoded
  value; an object of the submission's own — an instance of its class, a
  function it made — stays here and is sent as a handle), ``error`` (type,
  message, where in the submission) or ``bad_return`` (a value that cannot
  be encoded); ``("objcall", id, method, args, kwargs)`` and ``("objget", id,
  name)`` use a handle's object; while a call runs, the
  worker may send ``callback`` requests for functions the grader passed in,
  which the grader answers with ``("return", value)`` or ``("raise", type, message)``.
  An answer to a call also carries its ``effects``: the arrays and robots among the
  arguments that the call changed, so that side effects reach the grader as in-process;
- ``("loop", topic, name, simulator, args, kwargs, slot, command, answer)`` runs a closed
  loop with the submission's function as the controller (:func:`labkit.grading.loops.record`)
  and answers as a call does, with what each step asked and answered;
- ``("seed", n)`` seeds numpy's legacy global generator and ``random`` (sent before each
  test, no answer), so that code using them gets the same numbers every run;
- ``("substitute", topic, {name: function})`` puts the grader's functions (called back) in
  the place of the submission's own in its module (no answer; see
  :func:`labkit.grading.checks.graded_with`).

On ``SIGUSR1`` the worker writes its Python stack to :data:`STACK_FILE` in its working
directory (:mod:`faulthandler`, which works in the middle of a C call too): the grader asks
for it when a time limit is reached, to say where the code was.

Robots (any class with ``_compact_pickle``: the arm, the quadruped) arrive as a
cache token plus their state; the worker keeps one copy per token. Send-once objects (a
class with ``_send_once``) arrive by value with their token the first time, then as the
token alone.
"""

from __future__ import annotations

import builtins
import inspect
import io
import os
import pickle
import sys
import traceback
import types
from pathlib import Path
from typing import Any

from labkit.grading import loops
from labkit.grading.wire import (
    EncodeError,
    FrameReader,
    encode_value,
    read_pickled,
    unpack_arrays,
    write_message,
)

__all__ = ["BOOT", "STACK_FILE", "main"]

#: where the worker writes its stack when the grader asks (in its working directory)
STACK_FILE = ".labkit-stack.txt"
#: the open stack file (faulthandler writes to its descriptor; it must stay open)
_stack_file = None

#: what ``python -I -S -c`` runs; ``sys.argv[1]`` is the JSON configuration
BOOT = (
    "import json, sys\n"
    "config = json.loads(sys.argv[1])\n"
    "sys.path[:0] = config['path']\n"
    "from labkit.grading.worker import main\n"
    "main(config)\n"
)
_MESSAGE_LIMIT = 4000


#: CPU seconds a worker may use in all (a backstop: the grader kills it long before)
CPU_LIMIT = 3600


def _die_with_parent(parent: int | None) -> None:
    """Linux: be killed when the grader dies (a worker stuck in a loop would outlive it)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass
    if parent is not None and os.getppid() != parent:  # the grader died before we got here
        os._exit(1)


def _limit_resources(memory: int | None, file_size: int | None) -> None:
    try:
        import resource
    except ImportError:  # pragma: no cover - not POSIX
        return
    resource.setrlimit(resource.RLIMIT_CPU, (CPU_LIMIT, CPU_LIMIT))
    if memory:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    if file_size:
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_size, file_size))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def _text(error: BaseException) -> str:
    try:
        text = str(error)
    except Exception:  # a student's exception with a broken __str__
        text = f"<{type(error).__name__} whose message cannot be shown>"
    return text if len(text) <= _MESSAGE_LIMIT else text[:_MESSAGE_LIMIT] + " … (truncated)"


class _Callback:
    """A function of the grader's, called through the pipe."""

    def __init__(self, worker: _Worker, ident: int):
        self._worker, self._ident = worker, ident

    def __call__(self, *args, **kwargs):
        return self._worker.callback(self._ident, args, kwargs)

    def __repr__(self) -> str:
        return f"<function of the grader #{self._ident}>"


class _Unpickler(pickle.Unpickler):
    def __init__(self, data: bytes, worker: _Worker):
        super().__init__(io.BytesIO(data))
        self.worker = worker

    def persistent_load(self, pid):
        kind = pid[0]
        if kind == "callback":
            return _Callback(self.worker, pid[1])
        if kind == "robot":
            return self.worker.robot(*pid[1:])
        if kind == "object":
            return self.worker.objects[pid[1]]
        if kind == "once":
            _, token, value = pid
            if value is None:
                return self.worker.once[token]
            self.worker.once[token] = value
            return value
        raise pickle.UnpicklingError(f"unknown persistent id {kind!r}")


class _Worker:
    def __init__(self, config: dict):
        self.requests, self.replies = config["fds"]
        self.reader = FrameReader(self.requests)
        self.folder = Path(config["submission"])
        self.displays: dict[str, str] = config["displays"]
        self.modules: dict[str, types.ModuleType] = {}
        self.robots: dict[int, Any] = {}
        self.states: dict[int, dict] = {}
        #: the token of each robot copy, by the copy's id
        self.tokens: dict[int, int] = {}
        #: send-once objects of the grader's, by token
        self.once: dict[int, Any] = {}
        #: objects of the submission the grader holds handles to, by number
        self.objects: list[Any] = []
        #: per topic, the submission's own functions that the grader's versions replace now
        self.originals: dict[str, dict[str, Any]] = {}

    # ----------------------------------------------------------- messages
    def send(self, kind: str, **fields) -> None:
        write_message(self.replies, {"kind": kind, **fields})

    def send_value(self, kind: str, value, **fields) -> None:
        blobs: list[bytes] = []
        tree = encode_value(value, blobs, hook=self.handle_of)
        write_message(self.replies, {"kind": kind, "value": tree, **fields}, blobs)

    def receive(self):
        return _Unpickler(read_pickled(self.reader), self).load()

    # ------------------------------------------------------------ objects
    def handle_of(self, value) -> dict | None:
        """A handle for an object of the submission (an instance of its classes, a function
        it made): the object stays here, the grader gets its number, type and methods."""
        module = getattr(type(value), "__module__", None) or ""
        own = module.startswith("_labkit_student_") or isinstance(
            value, types.FunctionType | types.MethodType
        )
        if not own or isinstance(value, type | types.ModuleType):
            return None
        self.objects.append(value)
        methods = sorted(
            name
            for name in dir(type(value))
            if not name.startswith("_") and callable(getattr(type(value), name, None))
        )
        return {
            "id": len(self.objects) - 1,
            "type": type(value).__qualname__[:200],
            "callable": callable(value),
            "methods": methods[:200],
        }

    # ------------------------------------------------------------- robots
    def robot(self, token: int, build, saved: dict, added: dict):
        import numpy as np

        from labkit.robots import _pickle as _robot_pickle

        if saved is not None and isinstance(saved["vector"], bytes):
            saved = {**saved, "vector": np.frombuffer(saved["vector"], dtype=float).copy()}
        if build is not None:
            cls, recipe, model = build
            robot = self.robots[token] = _robot_pickle.rebuild(cls, recipe, model, saved, added)
            self.tokens[id(robot)] = token
            self.states[token] = saved
            return robot
        robot = self.robots[token]
        target = saved if saved is not None else self.states[token]
        # the copy is reset to the grader's state unless it still holds it (saves mj_forward)
        if not _robot_pickle.same_state(_robot_pickle.state(robot), target):
            _robot_pickle.apply_state(robot, target)
        self.states[token] = target
        if added is not None:
            vars(robot).update(added)
        return robot

    # ------------------------------------------------------------ modules
    def module(self, topic: str) -> types.ModuleType:
        from labkit import submission

        if topic in self.modules:
            return self.modules[topic]
        display = self.displays.get(topic, f"{topic}.py")
        path = self.folder / f"{topic}.py"
        if not path.is_file():
            raise submission.SubmissionError(f"the submission has no {display}")
        module = submission._load(f"_labkit_student_{topic}", path.resolve(), topic, display)
        self.modules[topic] = module
        return module

    def describe_module(self, module: types.ModuleType) -> tuple[dict, dict]:
        functions, values = {}, {}
        names = getattr(module, "__all__", None)
        if not isinstance(names, list | tuple):
            names = [n for n in vars(module) if not n.startswith("_")]
        for name in [n for n in names if isinstance(n, str)]:
            value = getattr(module, name, None)
            if isinstance(value, types.ModuleType):
                continue
            if callable(value):
                functions[name] = _parameters(value)
                continue
            try:
                blobs: list[bytes] = []
                encode_value(value, blobs)
            except EncodeError:
                continue
            values[name] = value
        return functions, values

    def substitute(self, topic: str, functions: dict, refused: dict | None = None) -> None:
        """Put the grader's ``functions`` (callbacks) in the place of the submission's own in
        its module's globals, after restoring what an earlier substitution replaced: the
        submission's other functions then call the grader's versions. Each name of
        ``refused`` (name → message) becomes a function that raises a ``SubmissionError``
        with the message (a function that did not finish before is not run again)."""
        functions = {**{n: _refuser(m) for n, m in (refused or {}).items()}, **functions}
        from labkit.submission import SubmissionError

        try:
            module = self.module(topic)
        except SubmissionError:
            return  # the next request for the topic says why it does not load
        names = vars(module)
        saved = self.originals.setdefault(topic, {})
        for name, value in saved.items():
            if value is _ABSENT:
                names.pop(name, None)
            else:
                names[name] = value
        saved.clear()
        for name, function in functions.items():
            saved[name] = names.get(name, _ABSENT)
            names[name] = function

    # --------------------------------------------------------- requests
    def load(self, topic: str) -> None:
        from labkit.submission import SubmissionError

        try:
            module = self.module(topic)
        except SubmissionError as error:
            self.send("load_error", message=_text(error))
            return
        functions, values = self.describe_module(module)
        for name, original in self.originals.get(topic, {}).items():  # the submission's own
            if name in functions and callable(original):
                functions[name] = _parameters(original)
        self.send_value("loaded", values, functions=functions)

    def call(self, topic: str, name: str, args: tuple, kwargs: dict) -> None:
        self.invoke(lambda: getattr(self.module(topic), name), args, kwargs, effects=True)

    def invoke(
        self, target, args: tuple, kwargs: dict, effects: bool = False, watched=None
    ) -> None:
        """Call ``target()(*args, **kwargs)`` and send the result (or what it raised).

        With ``effects``, what the call did to its arguments (or to ``watched``, another
        ``(args, kwargs)``) comes back with the answer: the new contents of every array
        argument it changed in place and the state of every robot it changed, so that the
        grader's copies end up as they would in-process.
        """
        args_seen, kwargs_seen = watched if watched is not None else (args, kwargs)
        before = self.snapshot(args_seen, kwargs_seen) if effects else None
        try:
            value = target()(*args, **kwargs)
        except BaseException as error:  # noqa: BLE001 - every student error is reported
            self.reply("error", before, args_seen, kwargs_seen, **self.error_fields(error))
            return
        try:
            self.reply("result", before, args_seen, kwargs_seen, value=(value,))
        except EncodeError as error:
            self.reply("bad_return", before, args_seen, kwargs_seen, message=str(error))

    def reply(self, kind: str, before, args, kwargs, value: tuple = (), **fields) -> None:
        """Send an answer: ``value`` (a 1-tuple) encoded safely, and the argument effects."""
        blobs: list[bytes] = []
        if value:
            fields["value"] = encode_value(value[0], blobs, hook=self.handle_of)
        changed = self.effects(before, args, kwargs) if before is not None else []
        if changed:
            fields["effects"] = encode_value(changed, blobs)
        write_message(self.replies, {"kind": kind, **fields}, blobs)

    def snapshot(self, args: tuple, kwargs: dict) -> dict:
        """What the call may change, by slot: the bytes of each numeric array argument, and
        the state of each robot argument (a robot of the grader's holds the state it was sent)."""
        import numpy as np

        from labkit.robots import _pickle as _robot_pickle

        saved = {}
        for slot, value in _slots(args, kwargs):
            if type(value) is np.ndarray and value.dtype.kind in "biufc":
                saved[slot] = (value.shape, value.dtype, value.tobytes())
            elif _robot_pickle.is_robot(value):
                token = self.tokens.get(id(value))
                if self.robots.get(token) is not value:
                    token = None  # not a copy of the grader's robot
                known = self.states.get(token) if token is not None else None
                saved[slot] = (token, known or _robot_pickle.state(value))
        return saved

    def effects(self, before: dict, args: tuple, kwargs: dict) -> list:
        """``[[slot, "array", new contents] | [slot, "robot", vector, time, timestep], ...]``
        for the arguments the call changed (a slot is a position or a keyword); a robot of the
        grader's that changed keeps its new state as the one the grader holds (the grader
        applies the same), so that the next call does not reset it."""
        import numpy as np

        from labkit.robots import _pickle as _robot_pickle

        changed = []
        for slot, value in _slots(args, kwargs):
            old = before.get(slot)
            if old is None:
                continue
            if type(value) is np.ndarray:
                shape, dtype, data = old
                if value.shape == shape and value.dtype == dtype and value.tobytes() != data:
                    changed.append([slot, "array", value])
            elif _robot_pickle.is_robot(value):
                token, state = old
                now = _robot_pickle.state(value)
                if not _robot_pickle.same_state(now, state):
                    changed.append([slot, "robot", now["vector"], now["time"], now["timestep"]])
                    if token is not None:
                        self.states[token] = now
        return changed

    def error_fields(self, error: BaseException) -> dict:
        from labkit.grading.feedback import with_line_numbers
        from labkit.submission import submission_file

        with_line_numbers(error)
        where, raised_there = None, False
        for frame in traceback.extract_tb(error.__traceback__):
            info = submission_file(frame.filename)
            raised_there = info is not None
            if raised_there:
                where = [info[1], frame.lineno]
        cls = type(error)
        return {
            "refused": getattr(error, "_labkit_refused", False) is True,
            "type": cls.__name__,
            "builtin": cls.__module__ == "builtins"
            and getattr(builtins, cls.__name__, None) is cls,
            "message": _text(error),
            "where": where,
            "raised_there": raised_there,
        }

    def callback(self, ident: int, args: tuple, kwargs: dict):
        try:
            blobs: list[bytes] = []
            tree = encode_value([list(args), kwargs], blobs)
        except EncodeError as error:
            raise TypeError(f"a function of the grader was called with {error}") from None
        write_message(self.replies, {"kind": "callback", "id": ident, "args": tree}, blobs)
        reply = self.receive()
        if reply[0] == "return":
            return reply[1]
        _, type_name, message = reply
        cls = getattr(builtins, type_name, None)
        if not (isinstance(cls, type) and issubclass(cls, Exception)):
            cls = RuntimeError
        raise cls(message)

    def serve(self) -> None:
        self.send("ready", pid=os.getpid())
        while True:
            try:
                request = self.receive()
            except EOFError:
                return
            except Exception as error:  # noqa: BLE001 - a request this worker cannot take
                self.send("internal", message=_text(error), type=type(error).__name__)
                continue
            try:
                self.handle(request)
            except Exception as error:  # noqa: BLE001
                self.send("internal", message=_text(error), type=type(error).__name__)

    def handle(self, request: tuple) -> None:
        """Answer one request (see the module docstring)."""
        if request[0] == "load":
            self.load(request[1])
        elif request[0] == "call":
            self.call(*request[1:])
        elif request[0] == "fastcall":
            _, topic, name, args, kwargs, robots = request
            args, kwargs = list(unpack_arrays(args)), unpack_arrays(kwargs)
            for slot in robots:
                target = args if isinstance(slot, int) else kwargs
                target[slot] = self.robot(*target[slot][1:])
            self.call(topic, name, tuple(args), kwargs)
        elif request[0] == "loop":  # a closed loop with a submission's function inside
            _, topic, name, simulator, args, kwargs, slot, command, answer = request
            self.invoke(
                lambda: loops.record,
                (getattr(self.module(topic), name), simulator, args, kwargs, slot, command, answer),
                {},
                effects=True,
                watched=command,
            )
        elif request[0] == "objcall":  # a method (or the object itself) of a handle
            _, ident, name, args, kwargs = request
            target = self.objects[ident]
            self.invoke(lambda: target if name is None else getattr(target, name), args, kwargs)
        elif request[0] == "objget":
            _, ident, name = request
            try:
                value = getattr(self.objects[ident], name)
            except BaseException as error:  # noqa: BLE001
                self.send("error", **self.error_fields(error))
                return
            try:
                self.reply("result", None, (), {}, value=(value,))
            except EncodeError as error:
                self.reply("bad_return", None, (), {}, message=str(error))
        elif request[0] == "seed":  # the global random state, seeded per test (no answer)
            import random

            import numpy as np

            np.random.seed(request[1])  # noqa: NPY002 - the legacy generator is what is seeded
            random.seed(request[1])
        elif request[0] == "substitute":  # the grader's versions of exercise functions (no answer)
            self.substitute(*request[1:])
        elif request[0] == "forget":  # robots and send-once objects the grader no longer has
            for token in request[1]:
                robot = self.robots.pop(token, None)
                self.tokens.pop(id(robot), None)
                self.states.pop(token, None)
                self.once.pop(token, None)
        elif request[0] == "exit":
            sys.exit(0)


#: a name the submission's module did not define before a substitution
_ABSENT = object()


def _refuser(message: str):
    """A stand-in that raises ``SubmissionError(message)``, marked as the grader's refusal."""
    from labkit.submission import SubmissionError

    def refused(*args, **kwargs):
        error = SubmissionError(message)
        error._labkit_refused = True
        raise error

    return refused


def _slots(args: tuple, kwargs: dict):
    yield from enumerate(args)
    yield from kwargs.items()


def _parameters(function) -> list[list] | None:
    """``[[name, kind, has_default], ...]`` of ``function``, or None if it has no signature."""
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        return None
    return [
        [p.name, p.kind.name, p.default is not inspect.Parameter.empty]
        for p in signature.parameters.values()
    ]


class _GraderModules:
    """Refuses the grader's modules that the worker has not loaded itself (the graders' checks,
    the runner's internals): a submission must not hand the grader its own answers, e.g. a
    numerical Jacobian from ``labkit.grading.checks.difference_quotient``."""

    def find_spec(self, name: str, path=None, target=None):
        if name.startswith("labkit.grading.") and name not in sys.modules:
            raise ImportError(
                f"{name} belongs to the grader and is not available to a submission; "
                "write the computation yourself"
            )
        return None


def main(config: dict) -> None:
    """Serve the grader (see the module docstring); returns when the grader closes the pipe."""
    global _stack_file
    _die_with_parent(config.get("parent"))
    import faulthandler
    import signal

    _stack_file = open(STACK_FILE, "w")  # noqa: SIM115 - open for the worker's lifetime
    faulthandler.register(signal.SIGUSR1, file=_stack_file, all_threads=False, chain=False)
    _limit_resources(config.get("memory"), config.get("file_size"))
    sys.dont_write_bytecode = False
    os.environ["LABKIT_SUBMISSION"] = config["submission"]
    import numpy  # noqa: F401  (imported before the submission, outside its time)

    import labkit  # noqa: F401
    from labkit import submission

    sys.meta_path.insert(0, _GraderModules())  # from here on, the submission's imports
    worker = _Worker(config)
    submission._resolver = worker.module  # labkit.exercise() inside the submission
    # numpy and labkit live as long as the worker: the collector need not walk them on every
    # collection (a closed loop makes thousands of calls; see labkit.grading.plugin)
    import gc

    gc.freeze()
    worker.serve()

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
  :func:`labkit.grading.checks.graded_with`). The submission's modules (loaded, described,
  substituted) are kept by :mod:`labkit.grading.student_modules`.

On ``SIGUSR1`` the worker writes its Python stack to :data:`STACK_FILE` in its working
directory (:mod:`faulthandler`, which works in the middle of a C call too): the grader asks
for it when a time limit is reached, to say where the code was.

Robots (objects of a simulated type, :func:`labkit.returns.simulated_type`: the arm, the
quadruped) arrive as a cache token plus their state; the worker keeps one copy per token. Send-once objects (a
class with ``_send_once``) arrive by value with their token the first time, then as the
token alone. These copies, and what a call did to its arguments, are kept by
:mod:`labkit.grading.copies`.
"""

from __future__ import annotations

import builtins
import io
import os
import pickle
import sys
import traceback
import types
from pathlib import Path
from typing import Any

from labkit.grading import loops
from labkit.grading.copies import Copies
from labkit.grading.student_modules import StudentModules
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
            return self.worker.copies.robot(*pid[1:])
        if kind == "object":
            return self.worker.objects[pid[1]]
        if kind == "once":
            _, token, value = pid
            if value is None:
                return self.worker.copies.once[token]
            self.worker.copies.once[token] = value
            return value
        raise pickle.UnpicklingError(f"unknown persistent id {kind!r}")


class _Worker:
    def __init__(self, config: dict):
        self.requests, self.replies = config["fds"]
        self.reader = FrameReader(self.requests)
        self.modules = StudentModules(Path(config["submission"]), config["displays"])
        #: the copies of the grader's robots and send-once objects
        self.copies = Copies()
        #: objects of the submission the grader holds handles to, by number
        self.objects: list[Any] = []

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

    # --------------------------------------------------------- requests
    def load(self, topic: str) -> None:
        from labkit.submission import SubmissionError

        try:
            self.modules.module(topic)
        except SubmissionError as error:
            self.send("load_error", message=_text(error))
            return
        functions, values = self.modules.describe(topic)
        self.send_value("loaded", values, functions=functions)

    def call(self, topic: str, name: str, args: tuple, kwargs: dict) -> None:
        self.invoke(lambda: getattr(self.modules.module(topic), name), args, kwargs, effects=True)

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
        before = self.copies.snapshot(args_seen, kwargs_seen) if effects else None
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
        changed = self.copies.effects(before, args, kwargs) if before is not None else []
        if changed:
            fields["effects"] = encode_value(changed, blobs)
        write_message(self.replies, {"kind": kind, **fields}, blobs)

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
                target[slot] = self.copies.robot(*target[slot][1:])
            self.call(topic, name, tuple(args), kwargs)
        elif request[0] == "loop":  # a closed loop with a submission's function inside
            _, topic, name, simulator, args, kwargs, slot, command, answer = request
            self.invoke(
                lambda: loops.record,
                (
                    getattr(self.modules.module(topic), name),
                    simulator,
                    args,
                    kwargs,
                    slot,
                    command,
                    answer,
                ),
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
            self.modules.substitute(*request[1:])
        elif request[0] == "forget":  # robots and send-once objects the grader no longer has
            self.copies.forget(request[1])
        elif request[0] == "exit":
            sys.exit(0)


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
    submission._resolver = worker.modules.module  # labkit.exercise() inside the submission
    # numpy and labkit live as long as the worker: the collector need not walk them on every
    # collection (a closed loop makes thousands of calls; see labkit.grading.plugin)
    import gc

    gc.freeze()
    worker.serve()

"""The grader's side of isolation for one pytest run: one student worker, proxies per topic.

:class:`Session` starts the worker (:mod:`labkit.grading.sandbox`), sends it
requests (:class:`~labkit.grading.calls.Call`), serves its callbacks, applies the
side effects it reports to the grader's own arguments, and turns its answers
into values, student exceptions (:func:`~labkit.grading.feedback.student_exception`) or
clear errors. What the grader puts in the place of the submission's functions, and tells
the worker before each request, is kept by :mod:`labkit.grading.substitutions`.
"""

from __future__ import annotations

import atexit
import os
import pickle
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np

from labkit import returns
from labkit.grading import template as templates
from labkit.grading import wire
from labkit.grading.calls import Call, robot_token
from labkit.grading.feedback import TimeLimitExceeded, Where, describe_exit, student_exception
from labkit.grading.proxies import ProxyFunction, ProxyModule, RemoteObject
from labkit.grading.sandbox import DEFAULT_MEMORY_LIMIT, Staging, WorkerProcess, release_core
from labkit.grading.substitutions import Substitutions
from labkit.submission import ROOT, GraderInterrupt, SubmissionError, topics

__all__ = ["Session", "WorkerDied"]


#: a frame of faulthandler's dump: ``  File "/…/planning.py", line 12 in steer``
_FRAME = re.compile(r'^\s*File "(?P<path>[^"]+)", line (?P<line>\d+) in (?P<name>\S+)', re.M)


class WorkerDied(SubmissionError):
    """The worker process ended while it ran the submission's code."""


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
        self.staging: Staging | None = None
        self.worker: WorkerProcess | None = None
        self.proxies: dict[str, ProxyModule] = {}
        self.failed: dict[str, str] = {}  # topic → why it cannot be loaded (fails fast)
        #: the running test's seed, sent to the worker before its next request
        self._seed: int | None = None
        self._seed_sent = False
        #: the grader's versions of exercise functions, and the functions refused
        self.substitutions = Substitutions()
        #: while the worker's stack is read after a time limit (the alarm does not repeat then)
        self.locating = False
        atexit.register(self.close)

    def seed(self, value: int) -> None:
        """Seed the worker's global random generators with ``value`` before its next call
        (and again for a worker started later in the same test)."""
        self._seed, self._seed_sent = int(value), False

    @property
    def substitutes(self) -> dict[str, dict[str, Callable]]:
        """Per topic, the grader's versions of exercise functions (:meth:`substitute`)."""
        return self.substitutions.substitutes

    def substitute(self, topic: str, functions: dict[str, Callable]) -> None:
        """The grader's ``functions`` for the submission's own in ``topic`` from the next
        request on (:meth:`Substitutions.substitute`; an empty dict gives its own back)."""
        self.substitutions.substitute(topic, functions)

    def refuse(self, topic: str, name: str, message: str) -> None:
        """``name`` of ``topic`` raises ``SubmissionError(message)`` at once from now on
        (:meth:`Substitutions.refuse`)."""
        self.substitutions.refuse(topic, name, message)

    def where(self, worker: WorkerProcess) -> Where | None:
        """Where ``worker``'s code is now (its stack, asked for; None when it cannot say or is
        not in the submission): the outermost and innermost frames in the submission."""
        folder = str(self.staging.submission) + os.sep if self.staging is not None else None
        if folder is None:
            return None
        frames = [
            (m["path"], int(m["line"]), m["name"])
            for m in _FRAME.finditer(worker.stack())
            if m["path"].startswith(folder)
        ]
        if not frames:
            return None
        (inner_path, line, inner), (outer_path, _, outer) = frames[0], frames[-1]  # newest first
        return Where(Path(outer_path).stem, outer, inner, self.display(Path(inner_path).stem), line)

    @property
    def memory_text(self) -> str:
        return f"{self.memory / 2**30:g} GB"

    def display(self, topic: str) -> str:
        return f"{self.prefix}{topic}.py"

    # ------------------------------------------------------------ worker
    def start(self) -> None:
        """Start a worker if none is running: forked from this run's worker template (which
        has imported numpy, MuJoCo and labkit), or started fresh (it imports them at once)."""
        if self.worker is not None and not self.worker.dead:
            return
        if self.worker is not None:
            self.worker.close()
            self.worker = None
        template = templates.connected()
        if template is not None and not template.broken:
            self.worker = self._forked(template)
        if self.worker is None:
            if self.staging is not None and not self.staging.lib.is_dir():
                self.staging.remove()  # staged for a forked worker: a fresh one needs labkit
                self.staging = None
            if self.staging is None:
                self.staging = Staging.create(self.root, self.folder)
            self.worker = WorkerProcess(self.staging, self._displays(), self.memory)
        self._seed_sent = False
        self.substitutions.new_worker()
        for proxy in self.proxies.values():
            proxy._loaded = False

    def _displays(self) -> dict[str, str]:
        return {p.stem: self.display(p.stem) for p in self.staging.submission.glob("*.py")}

    def _forked(self, template) -> WorkerProcess | None:
        """A worker forked from ``template``, or None where it cannot fork one."""
        if self.staging is None:
            self.staging = Staging.create(self.root, self.folder, library=False)
        try:
            return WorkerProcess(self.staging, self._displays(), self.memory, template)
        except OSError:  # the template is gone: this worker and the next start fresh
            return None

    def close(self) -> None:
        if self.worker is not None:
            self.worker.close()
            self.worker = None
        release_core()
        if self.staging is not None:
            self.staging.remove()
            self.staging = None

    def mark(self) -> tuple[WorkerProcess | None, int]:
        """Where the worker's output stands now (see :meth:`printed_since`)."""
        worker = self.worker
        return worker, worker.total if worker is not None else 0

    def printed_since(self, mark: tuple[WorkerProcess | None, int], limit: int = 800) -> str:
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

    def _died(self, worker: WorkerProcess) -> WorkerDied:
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
        call = Call(worker)
        try:
            generation = worker.callback_generation
            substitutions = self.substitutions.messages(worker, call)
            if message[0] == "call":
                payload = call.dumps_call(*message[1:])
            else:
                payload = call.dumps(message)
            if worker.callback_generation != generation:  # the numbers were given anew
                substitutions = self.substitutions.messages(worker, call)
        except (pickle.PicklingError, TypeError, AttributeError) as error:
            worker.robots.clear()  # what was marked as sent was not sent
            worker.once.clear()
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
                    worker.once.discard(token)
                worker.send(pickle.dumps(("forget", tokens)))
            if self._seed is not None and not self._seed_sent:
                worker.send(pickle.dumps(("seed", self._seed)))
                self._seed_sent = True
            for message in substitutions:
                worker.send(message)
            worker.share_core()
            worker.send(payload)
            worker.wait_answer()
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
        except TimeLimitExceeded as error:  # say where the code was before the worker goes
            if error.where is None:
                self.locating = True  # the repeated alarm waits (labkit.grading.plugin)
                try:
                    error.locate(self.where(worker))
                finally:
                    self.locating = False
            raise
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
        self.substitutions.check(topic, name)
        reply = self.request(("call", topic, name, args, kwargs))
        self._apply_effects(reply, args, kwargs)
        return self._answer(reply, name)

    def loop(self, function: ProxyFunction, simulator, args: list, kwargs: dict, slot, command):
        """Run ``simulator`` in the worker with the submission's ``function`` as its controller
        in ``slot`` (see :mod:`labkit.grading.loops`): what it asked and answered at each step.
        What the loop did to the robots among the command's arguments comes back as a call's
        effects do."""
        if function._problem is not None:
            raise SubmissionError(function._problem)
        topic, name = function._topic, function.__name__
        self.substitutions.check(topic, name)
        template = (tuple(command.args), dict(command.kwargs))
        answer = (tuple(command.shape), bool(command.finite))
        message = ("loop", topic, name, simulator, args, kwargs, slot, template, answer)
        reply = self.request(message)
        self._apply_effects(reply, *template)
        recorded = self._answer(reply, name)
        if not (
            isinstance(recorded, dict)
            and isinstance(recorded.get("inputs"), np.ndarray)
            and isinstance(recorded.get("answers"), np.ndarray)
            and isinstance(recorded.get("stop"), list)
            and len(recorded["stop"]) <= 1
            and recorded["inputs"].ndim == 2
            and recorded["answers"].shape[1:] == tuple(command.shape)
            and len(recorded["inputs"]) == len(recorded["answers"]) + len(recorded["stop"])
        ):
            raise SubmissionError("the process running your code sent a malformed answer")
        return recorded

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
            elif (
                kind == "robot"
                and (robot := returns.simulated_type(type(target)))
                and len(entry) == 5
            ):
                state = {
                    "vector": np.array(entry[2], dtype=float),
                    "time": float(entry[3]),
                    "timestep": float(entry[4]),
                }
                try:
                    robot.apply_state(target, state)
                except ValueError:
                    if self.worker is not None:  # the worker's copy changed: send it anew
                        self.worker.states.pop(robot_token(target), None)
                    raise wire.WireError("a robot state that does not fit the robot") from None
                if self.worker is not None:  # the worker's copy holds this state already
                    self.worker.states[robot_token(target)] = state

    def object_call(self, handle: RemoteObject, method: str | None, args: tuple, kwargs: dict):
        """Call ``handle`` (or its ``method``) in the worker."""
        ident = handle._check(self.worker)
        name = f"{handle._type}.{method}" if method else handle._type
        return self._answer(self.request(("objcall", ident, method, args, kwargs)), name)

    def object_get(self, handle: RemoteObject, name: str):
        """The attribute ``name`` of ``handle``'s object, from the worker."""
        ident = handle._check(self.worker)
        return self._answer(self.request(("objget", ident, name)), f"{handle._type}.{name}")

    def _handle(self, worker: WorkerProcess, tree) -> RemoteObject:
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
            raise student_exception(header, self.memory_text)
        if kind == "internal":
            raise RuntimeError(
                f"the student worker could not take the call ({header.get('type')}: "
                f"{str(header.get('message'))[:500]})"
            )
        if kind == "bad_return":
            raise SubmissionError(f"{name} returned {str(header.get('message'))[:500]}")
        raise SubmissionError("the process running your code sent a malformed answer")

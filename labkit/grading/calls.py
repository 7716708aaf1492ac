"""One call into the student worker: how its arguments are pickled.

Functions the graded test passes (lambdas, closures, bound methods) are not
sent: the worker gets a number by which it calls them back. Robots — any
object of a simulated type (:func:`labkit.returns.simulated_type`) — are sent
once per worker as what a copy is built from and then only as their state.
Objects whose class sets ``_send_once = True`` (values that do not change once built, such
as a trajectory programme with its CasADi functions: 16 MB a pickle) are sent once per
worker and then only as their token; the worker keeps its copy while the grader's lives.
Arrays, numbers, strings and robots take a fast path (the C pickler). The
grader knows no topic's classes: robots and return types bring their own
protocol.
"""

from __future__ import annotations

import functools
import io
import os
import pickle
import sys
import sysconfig
import types
import weakref

import numpy as np

from labkit import returns
from labkit.grading import wire
from labkit.grading.proxies import RemoteObject
from labkit.grading.sandbox import WorkerProcess, site_folders

__all__ = ["Call", "forwarded", "robot_token"]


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
        *site_folders(),
    ]
    return any(path.startswith(os.path.realpath(p) + os.sep) for p in prefixes)


def _own_class(cls: type) -> bool:
    """Whether ``cls`` is the graded test's own (the worker cannot import it)."""
    return "<" in cls.__qualname__ or not _importable_module(cls.__module__)


def forwarded(obj) -> bool:
    """Whether ``obj`` stays in the grader and is called back: the test's own functions,
    lambdas and closures, and partials and bound methods of them or of the test's own objects.
    A library function travels by name, and a partial or bound method of one by value (its
    arguments pickled like any other): a planning problem's collision check then runs in the
    worker, not as thousands of calls back into the grader (PRM: 2,430 callbacks, 0.53 s
    instead of 0.06 s, measured)."""
    if isinstance(obj, types.FunctionType):
        return "<" in obj.__qualname__ or not _importable_module(obj.__module__)
    if isinstance(obj, functools.partial):
        return forwarded(obj.func)
    if isinstance(obj, types.MethodType):
        return forwarded(obj.__func__) or _own_class(type(obj.__self__))
    return isinstance(obj, types.BuiltinMethodType) and not isinstance(
        getattr(obj, "__self__", None), types.ModuleType | type(None)
    )


def _kind(cls: type) -> str:
    if returns.simulated_type(cls) is not None:
        return "robot"
    if getattr(cls, "_send_once", False) is True:
        return "once"
    if issubclass(cls, RemoteObject):
        return "remote"
    if (
        issubclass(cls, types.FunctionType | types.MethodType | functools.partial)
        or cls is types.BuiltinMethodType
    ):
        return "function"
    return "plain"


#: argument types that take the fast way (:meth:`Call.dumps_call`); robot classes join on sight
_SIMPLE: dict[type, str] = {
    t: "plain" for t in (type(None), bool, int, float, str, bytes, np.ndarray, np.float64, np.int64)
}


def _simple_kind(value) -> str | None:
    """ "plain" or "robot" for an argument that can take the fast way, else None."""
    cls = type(value)
    kind = _SIMPLE.get(cls)
    if kind is None and returns.simulated_type(cls) is not None:
        kind = _SIMPLE[cls] = "robot"
    return kind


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
        if _simple_kind(item) != "plain" and _container_kind(item, depth + 1) is None:
            return None
    return "plain"


#: type → how the pickler treats its instances: "plain", "robot" or "function" (decided per object)
_kinds: dict[type, str] = {}


class _Pickler(pickle.Pickler):
    """Pickles arguments; functions become callbacks and robots cache tokens."""

    def __init__(self, buffer: io.BytesIO, call: Call):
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
        if kind == "once":
            return self.call.once(obj)
        if kind == "remote":
            return ("object", obj._check(self.call.worker))
        if forwarded(obj):
            return ("callback", self.call.worker.callback_id(obj))
        return None


#: id of a robot or send-once object → (a weak reference to it, its token); by identity, not
#: equality (two equal frozen dataclasses are two objects)
_tokens: dict[int, tuple[weakref.ref, int]] = {}
_next_token = iter(range(1, 2**62))


def robot_token(robot) -> int:
    """A number that stands for ``robot`` (or a send-once object) as long as it lives (the
    worker's cache key)."""
    key = id(robot)
    entry = _tokens.get(key)
    if entry is not None and entry[0]() is robot:
        return entry[1]
    token = next(_next_token)
    _tokens[key] = (weakref.ref(robot, lambda _, key=key: _tokens.pop(key, None)), token)
    return token


class Call:
    """One call into the worker: the callbacks it may use and the robots it sends."""

    def __init__(self, worker: WorkerProcess):
        self.worker = worker
        self.callback_error: BaseException | None = None
        #: whether a robot's extra attributes must be sent (they need the full pickler)
        self.extras_sent = False
        #: ids of the send-once objects being pickled by value now (in their first reference)
        self._inlining: set[int] = set()

    def dumps(self, value) -> bytes:
        buffer = io.BytesIO()
        _Pickler(buffer, self).dump(value)
        return buffer.getvalue()

    def dumps_call(self, topic: str, name: str, args: tuple, kwargs: dict) -> bytes:
        """The call request; with only arrays, numbers, strings and robots as arguments, the
        fast way (the C pickler, robots swapped for their references)."""
        kinds = [_simple_kind(v) or _container_kind(v) for v in (*args, *kwargs.values())]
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
            if _simple_kind(value) == "robot":
                args[index] = self.robot(value)
                robots.append(index)
        kwargs = dict(kwargs)
        for key, value in kwargs.items():
            if _simple_kind(value) == "robot":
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
        token = robot_token(robot)
        kind = returns.simulated_type(type(robot))
        build = None
        sent = self.worker.robots.get(token)
        if sent is None:
            build = (type(robot), *kind.build(robot))
            weakref.finalize(robot, self.worker.forgotten.append, token)  # the worker drops it
        extras = kind.extras(robot)
        signature = {k: id(v) for k, v in extras.items()}
        if sent is not None and sent == signature:
            extras = None
        else:
            self.extras_sent = self.extras_sent or bool(extras)
        self.worker.robots[token] = signature
        state = kind.state(robot)
        if build is None and kind.same_state(state, self.worker.states.get(token)):
            saved = None  # unchanged: the worker resets its copy to what it was sent last
        else:
            self.worker.states[token] = state
            saved = {**state, "vector": state["vector"].tobytes()}  # bytes pickle faster
        return ("robot", token, build, saved, extras)

    def once(self, obj):
        """The persistent id of a send-once object: its token and, the first time this worker
        gets it, the object itself (pickled by value inside the id); None while that value is
        being pickled (the object's own reference is then the value)."""
        if id(obj) in self._inlining:
            return None
        token = robot_token(obj)
        if token in self.worker.once:
            return ("once", token, None)
        self.worker.once.add(token)
        weakref.finalize(obj, self.worker.forgotten.append, token)  # the worker drops it
        self._inlining.add(id(obj))
        return ("once", token, obj)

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
        if (_simple_kind(value) or _container_kind(value)) == "plain":  # the C pickler
            self.worker.send(pickle.dumps(("return", value), pickle.HIGHEST_PROTOCOL))
        else:
            self.worker.send(self.dumps(("return", value)))

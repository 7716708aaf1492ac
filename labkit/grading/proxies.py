"""What the graded tests hold while grading: proxies of the submission's module, functions
and objects, each call of which runs in the student worker (through a
:class:`~labkit.grading.session.Session`)."""

from __future__ import annotations

import types
from pathlib import Path

from labkit.grading.interface import expected_interface, format_parameters, signature_problem
from labkit.submission import SubmissionError

__all__ = ["MissingFunction", "ProxyFunction", "ProxyModule", "RemoteObject"]


class MissingFunction(SubmissionError):
    """The submission lacks a function of the exercise's interface."""


class RemoteObject:
    """An object of the submission (an instance of its class, a function it returned) that
    stays in the worker: calling it or its methods runs there, and what they return comes
    back like any result. It equals only itself and is not an array."""

    def __init__(
        self,
        session,
        worker,
        ident: int,
        type_name: str,
        methods: frozenset[str],
        is_callable: bool,
    ):
        self._session, self._worker, self._ident = session, worker, ident
        self._type, self._methods, self._callable = type_name, methods, is_callable

    def _check(self, worker) -> int:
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

    def __init__(self, session, topic: str, name: str, problem: str | None):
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

    def __init__(self, session, topic: str, path: Path):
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

"""The submission's modules inside the student worker: imported once, described to the
grader, and given the grader's versions of exercise functions.

- :meth:`StudentModules.module` imports ``<topic>.py`` from the submission's folder as
  ``_labkit_student_<topic>`` (:func:`labkit.submission._load`), once per worker; inside
  the submission it is also what ``labkit.exercise(topic)`` returns.
- :meth:`StudentModules.describe` is what the grader's proxy learns of a module: its
  functions with their parameters (``[[name, kind, has_default], ...]``, or None without a
  signature) and its plain constants (the values :mod:`labkit.grading.wire` can encode),
  among the names of ``__all__`` (else the public names), modules left out. A function the
  grader has substituted is described by the submission's own: the proxy checks those
  parameters against the exercise's (:func:`labkit.grading.interface.signature_problem`).
- :meth:`StudentModules.substitute` puts the grader's functions (callbacks) in the place of
  the submission's own in the module's globals, after restoring what an earlier
  substitution replaced, so that the submission's other functions call the grader's
  versions (:func:`labkit.grading.checks.graded_with`); a refused function (one that did not
  finish within a time limit before) becomes one that raises at once.

This is all the worker knows of the submission itself, kept apart from the requests and
answers that the worker moves through its pipes.
"""

from __future__ import annotations

import inspect
import types
from pathlib import Path
from typing import Any

from labkit.grading.wire import EncodeError, encode_value

__all__ = ["StudentModules"]

#: a name the submission's module did not define before a substitution
_ABSENT = object()


class StudentModules:
    """The modules of the submission in ``folder``, by topic (``displays``: each topic's file
    name as the student reads it)."""

    def __init__(self, folder: Path, displays: dict[str, str]):
        self.folder = Path(folder)
        self.displays = displays
        self.loaded: dict[str, types.ModuleType] = {}
        #: per topic, the submission's own functions that the grader's versions replace now
        self.originals: dict[str, dict[str, Any]] = {}

    def module(self, topic: str) -> types.ModuleType:
        from labkit import submission

        if topic in self.loaded:
            return self.loaded[topic]
        display = self.displays.get(topic, f"{topic}.py")
        path = self.folder / f"{topic}.py"
        if not path.is_file():
            raise submission.SubmissionError(f"the submission has no {display}")
        module = submission._load(f"_labkit_student_{topic}", path.resolve(), topic, display)
        self.loaded[topic] = module
        return module

    def describe(self, topic: str) -> tuple[dict, dict]:
        """``(functions, values)`` of the loaded module ``topic`` (see the module docstring)."""
        module = self.loaded[topic]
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
        for name, original in self.originals.get(topic, {}).items():  # the submission's own
            if name in functions and callable(original):
                functions[name] = _parameters(original)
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


def _refuser(message: str):
    """A stand-in that raises ``SubmissionError(message)``, marked as the grader's refusal."""
    from labkit.submission import SubmissionError

    def refused(*args, **kwargs):
        error = SubmissionError(message)
        error._labkit_refused = True
        raise error

    return refused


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

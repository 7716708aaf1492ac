"""What the grader puts in the place of a submission's functions while it runs isolated, and
the requests that tell the student worker.

Per topic, two kinds, both kept by the grader's :class:`~labkit.grading.session.Session`:

- a **substitute**, the grader's version of an exercise function
  (:func:`labkit.grading.checks.graded_with`): the submission's other functions call it
  instead of their own, and it runs in the grader as a callback;
- a **refusal**, for a function that reached a time limit (the plugin's first hang): from
  then on a call of it raises ``SubmissionError(message)`` at once, in the grader (the call
  never reaches the worker) and in the worker (a call from the submission's other functions).

A substitute takes precedence over a refusal of the same name. The worker is told with
``("substitute", topic, functions, refused)`` requests before the grader's next request
(:mod:`labkit.grading.student_modules` applies them), and only for the topics whose
functions changed since it was last told. A substitute may travel as a callback number, so
all of them are sent again when the worker's numbers were given anew
(:attr:`~labkit.grading.sandbox.WorkerProcess.callback_generation`) and to every new worker,
which also gets the refusals of the workers before it.
"""

from __future__ import annotations

from collections.abc import Callable

from labkit.submission import SubmissionError

__all__ = ["Substitutions"]


class Substitutions:
    """The grader's substitutes and refusals, per topic, and what the worker has of them."""

    def __init__(self):
        #: per topic, the grader's versions of exercise functions the submission's own calls
        #: reach instead of its own (:meth:`substitute`)
        self.substitutes: dict[str, dict[str, Callable]] = {}
        #: per topic, functions that reached a time limit and are not run again (:meth:`refuse`)
        self.refused: dict[str, dict[str, str]] = {}
        #: per topic, what the worker has of them (substitutes and refusal messages, by name)
        self._sent: dict[str, dict[str, Callable | str]] = {}
        #: the worker's callback generation when it was last told
        self._generation = 0

    def substitute(self, topic: str, functions: dict[str, Callable]) -> None:
        """From the next request on, the submission's module ``topic`` calls the grader's
        ``functions`` (name → function, run in the grader as callbacks) instead of its own;
        an empty dict gives it its own back. A worker started later gets them too."""
        if functions:
            self.substitutes[topic] = dict(functions)
        else:
            self.substitutes.pop(topic, None)

    def refuse(self, topic: str, name: str, message: str) -> None:
        """From now on the submission's ``name`` of ``topic`` raises ``SubmissionError(message)``
        at once (it did not finish before): a call from the grader never reaches the worker,
        and in the worker (this one and the next) a call from the submission's other functions
        raises there. A substitution of :meth:`substitute` takes precedence."""
        self.refused.setdefault(topic, {})[name] = message

    def check(self, topic: str, name: str) -> None:
        """Raise the ``SubmissionError`` of a refused ``name`` of ``topic`` (not substituted)."""
        refused = self.refused.get(topic, {}).get(name)
        if refused is not None and name not in self.substitutes.get(topic, {}):
            raise SubmissionError(refused)

    def new_worker(self) -> None:
        """A new worker has none of them yet."""
        self._sent = {}

    def messages(self, worker, call) -> list[bytes]:
        """The requests that bring ``worker``'s substitutions up to date (pickled by ``call``,
        a :class:`~labkit.grading.calls.Call`); all of them again when its callback numbers
        were given anew."""
        if self._generation != worker.callback_generation:
            self._sent = {}
        messages = []
        for topic in sorted(set(self.substitutes) | set(self.refused) | set(self._sent)):
            functions = self.substitutes.get(topic, {})
            refused = {n: m for n, m in self.refused.get(topic, {}).items() if n not in functions}
            wanted = {**functions, **refused}
            sent = self._sent.get(topic, {})
            if wanted.keys() == sent.keys() and all(wanted[n] is sent[n] for n in wanted):
                continue
            messages.append(call.dumps(("substitute", topic, functions, refused)))
            self._sent[topic] = wanted
        self._generation = worker.callback_generation
        return messages

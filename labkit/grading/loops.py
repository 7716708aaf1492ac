"""A closed loop with a function of the submission's inside: run in the student's process,
replayed and judged in the grader's.

A graded closed loop calls the submission's controller at every step of a simulation
(a reactive-control simulation: 1,500–3,000 calls a run at 1 kHz). Isolated, each call
crossed the pipe to the worker and back: 0.3–0.6 ms of both processes' CPU a call, three
times what the simulation itself cost (the potential-field tests: 35 CPU-s isolated against
10 in process, measured). So the loop runs in the worker instead:

1. the worker runs ``simulator(*args, **kwargs)`` on its copies of the robots with a
   controller that calls the submission's function and records, at each step ``k``, the
   inputs ``x_k`` the simulator passed (``t, q, q̇``) and the answer ``u_k``; it stops at the
   first answer that is not a finite array of the expected shape (the grader's check would
   refuse it) or at the first exception (which comes back as the submission's error);
2. the grader runs the simulator itself, on its own model, with a controller that gives back
   ``u_k`` at its ``k``-th call after checking that its own simulation asks with the same
   ``x_k``: MuJoCo is deterministic, so a submission that leaves the simulation alone is
   replayed bit for bit, and one that changed it in its own process (a patched
   ``mj_step``, a moved obstacle) is told so and judged on the grader's physics.

The grader's run is the one the test judges; every answer passes through the same
:func:`~labkit.grading.checks.returned_array` as in process, so a wrong shape, a NaN or a
``None`` at step ``k`` gets the same message in both modes. In process (no worker),
:func:`closed_loop` is just the simulator with the :class:`Command` as its controller.

The submission's function is given as a :class:`Command`: the function, what to call it in
feedback, the shape of its answer, and its arguments, in which :class:`Input` stands for
what the simulator passes the controller (:data:`T`, :data:`Q`, :data:`QD`, or
:func:`at_time`\\ ``(f)`` for ``f(t)``). Array and list arguments are passed as fresh copies
at every call, so an answer that changes them in place changes nothing for the next step.

This module is loaded in the worker too (before the submission): it holds no answer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["QD", "Command", "Input", "Q", "T", "at_time", "closed_loop", "record"]


class Input:
    """The ``index``-th argument the simulator passes the controller, or ``function`` of it."""

    __slots__ = ("function", "index")

    def __init__(self, index: int, function: Callable | None = None):
        self.index, self.function = int(index), function

    def __getstate__(self):
        return (self.index, self.function)

    def __setstate__(self, state) -> None:
        self.index, self.function = state

    def resolve(self, inputs: tuple) -> Any:
        value = inputs[self.index]
        return value if self.function is None else self.function(value)


#: the time, joint positions and joint velocities a reactive-control simulation passes
T, Q, QD = Input(0), Input(1), Input(2)


def at_time(function: Callable[[float], Any]) -> Input:
    """``function(t)`` at each step (e.g. a moving obstacle's ``path.position``)."""
    return Input(0, function)


def _fresh(value):
    if type(value) is np.ndarray:
        return value.copy()
    if type(value) is list:
        return list(value)
    return value


def _arguments(args: tuple, kwargs: dict, inputs: tuple) -> tuple[list, dict]:
    def one(value):
        return value.resolve(inputs) if isinstance(value, Input) else _fresh(value)

    return [one(v) for v in args], {k: one(v) for k, v in kwargs.items()}


def _flat(inputs: tuple) -> np.ndarray:
    return np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in inputs])


@dataclass(frozen=True)
class Command:
    """The submission's ``function`` called at each step as ``function(*args, **kwargs)``
    (its :class:`Input` arguments filled in); ``what`` names it in feedback, ``shape`` is
    the shape of its answer (no ``None``: every step's answer has it); ``finite=False``
    lets NaN and inf through to the simulator (one that reports them itself)."""

    function: Callable
    what: str
    shape: tuple[int, ...]
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)
    finite: bool = True

    def __post_init__(self) -> None:
        if not all(isinstance(n, int) and n >= 0 for n in self.shape):
            raise ValueError(f"shape must be whole numbers, got {self.shape!r}")

    def __call__(self, *inputs):
        """One step in process: the function's answer, checked."""
        from labkit.grading.checks import returned_array

        args, kwargs = _arguments(self.args, self.kwargs, inputs)
        value = self.function(*args, **kwargs)
        return returned_array(value, self.what, self.shape, finite=self.finite)


class _Stop(BaseException):
    """Ends the worker's loop at an answer the grader refuses (not an Exception, so that no
    ``except Exception`` in the simulator catches it)."""


def record(
    function: Callable,
    simulator: Callable,
    args: list,
    kwargs: dict,
    slot: int | str,
    command: tuple,
    answer: tuple[tuple[int, ...], bool],
) -> dict:
    """Run in the worker: ``simulator`` with ``function`` (called with ``command``, the
    :class:`Command`'s ``(args, kwargs)``) in ``slot``; ``answer`` is the answers' shape and
    whether they must be finite. Returns ``{"inputs": (k, n), "answers": (k, *shape), "stop":
    [the refused answer] or []}``."""
    inputs_log: list[np.ndarray] = []
    answers: list[np.ndarray] = []
    stop: list = []
    template_args, template_kwargs = command
    shape, finite = answer

    def controller(*inputs):
        call_args, call_kwargs = _arguments(template_args, template_kwargs, inputs)
        value = function(*call_args, **call_kwargs)
        inputs_log.append(_flat(inputs))
        try:
            answer = None if value is None else np.array(value, dtype=float, copy=True)
        except (TypeError, ValueError, OverflowError):
            answer = None
        if answer is None or answer.shape != shape or (finite and not np.all(np.isfinite(answer))):
            stop.append(value)
            raise _Stop
        answers.append(answer)
        return answer.copy()

    args = list(args)
    if isinstance(slot, int):
        args[slot] = controller
    else:
        kwargs = {**kwargs, slot: controller}
    try:
        simulator(*args, **kwargs)
    except _Stop:
        pass
    width = inputs_log[0].size if inputs_log else 0
    return {
        "inputs": np.array(inputs_log, dtype=float).reshape(len(inputs_log), width),
        "answers": np.array(answers, dtype=float).reshape(len(answers), *shape),
        "stop": stop,
    }


class _Replay:
    """The grader's controller: the worker's answers, given back while the grader's own
    simulation asks what the worker's asked."""

    def __init__(self, command: Command, recorded: dict):
        self.command, self.step = command, 0
        self.inputs = np.asarray(recorded["inputs"], dtype=float)
        self.answers = np.asarray(recorded["answers"], dtype=float)
        self.stop = recorded["stop"]

    def __call__(self, *inputs):
        from labkit.grading.checks import returned_array

        k, what = self.step, self.command.what
        self.step += 1
        last = len(self.answers) + (1 if self.stop else 0)
        if k >= last or not np.array_equal(_flat(inputs), self.inputs[k]):
            raise AssertionError(
                f"{what}: at step {k} of the closed loop the grader's simulation passed "
                "another state than the simulation in the process running your code: the "
                "code changed the simulation there (its model, its state or MuJoCo itself). "
                "Only the grader's simulation counts; a controller computes its command from "
                "its arguments and leaves the simulation alone"
            )
        value = self.answers[k] if k < len(self.answers) else self.stop[0]
        return returned_array(value, what, self.command.shape, finite=self.command.finite)


def closed_loop(simulator: Callable, *args, **kwargs):
    """``simulator(*args, **kwargs)`` where one argument is a :class:`Command` (the
    controller): in process, the simulator calls it at each step; isolated, the loop runs in
    the worker and is replayed here (see the module docstring). Returns what the grader's
    ``simulator`` returns."""
    slots = [i for i, v in enumerate(args) if isinstance(v, Command)]
    slots += [k for k, v in kwargs.items() if isinstance(v, Command)]
    if len(slots) != 1:
        raise ValueError(f"closed_loop needs exactly one Command argument, got {len(slots)}")
    slot = slots[0]
    command = args[slot] if isinstance(slot, int) else kwargs[slot]
    function = command.function
    session = getattr(function, "_session", None)
    if session is None:  # in process: the plain loop
        return simulator(*args, **kwargs)
    from labkit.grading.calls import forwarded

    if forwarded(simulator):
        raise ValueError(
            f"closed_loop's simulator must be a library function the student's process can "
            f"import (a module-level function), got {simulator!r}"
        )
    rest = [None if i == slot else v for i, v in enumerate(args)]
    others = {k: v for k, v in kwargs.items() if k != slot}
    recorded = session.loop(function, simulator, rest, others, slot, command)
    replay = _Replay(command, recorded)
    if isinstance(slot, int):
        rest[slot] = replay
    else:
        others[slot] = replay
    return simulator(*rest, **others)

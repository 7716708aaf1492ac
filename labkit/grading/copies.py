"""The student worker's copies of the grader's objects, and what a call did to its arguments.

A robot (an object of a simulated type, :func:`labkit.returns.simulated_type`: the arm, the
quadruped) arrives as a cache token and a state: the first time with what its copy is built
from (how it was loaded, :mod:`labkit.robots.snapshots`), then as the token alone. The copy
is reset to the state the grader sent, or to the one the grader holds when none was sent,
unless it still holds it (which saves an ``mj_forward``). A send-once object (a class with ``_send_once``) arrives by
value with its token the first time, then as the token alone. The grader's ``forget``
request drops the copies of what it no longer has.

A call whose effects come back is bracketed by :meth:`Copies.snapshot` (before: the bytes
of each numeric array argument, the state of each robot argument) and :meth:`Copies.effects`
(after: the arguments that changed, ``[slot, "array", new contents]`` or ``[slot, "robot",
vector, time, timestep]``, a slot being a position or a keyword). The grader applies them to
its own arguments (:class:`labkit.grading.session.Session`), so that side effects reach it
as they would in-process. A copy of the grader's robot that a call changed keeps its new
state as the one the grader holds, since the grader applies the same: the next call then
does not reset it.

These are the worker's half of the bookkeeping that the grader keeps in its
:class:`~labkit.grading.sandbox.WorkerProcess` (what each token's copy holds). The two
halves must agree for a call with an arm to cost well under a millisecond, so the worker's
half lives in one place, apart from the requests it serves.
"""

from __future__ import annotations

from typing import Any

from labkit import returns

__all__ = ["Copies"]


class Copies:
    """The copies of the grader's robots and send-once objects in one worker, by token."""

    def __init__(self):
        self.robots: dict[int, Any] = {}
        #: the state the grader holds of each robot, by token
        self.states: dict[int, dict] = {}
        #: the token of each robot copy, by the copy's id
        self.tokens: dict[int, int] = {}
        #: send-once objects of the grader's, by token
        self.once: dict[int, Any] = {}

    def robot(self, token: int, build, saved: dict, added: dict):
        """The copy of robot ``token``: built from ``build`` (its class, recipe and model)
        when given, else the one kept, reset to ``saved`` (or the state the grader holds),
        with the attributes ``added`` set."""
        import numpy as np

        if saved is not None and isinstance(saved["vector"], bytes):
            saved = {**saved, "vector": np.frombuffer(saved["vector"], dtype=float).copy()}
        if build is not None:
            cls, recipe, model = build
            kind = returns.simulated_type(cls)
            robot = self.robots[token] = kind.rebuild(cls, recipe, model, saved, added)
            self.tokens[id(robot)] = token
            self.states[token] = saved
            return robot
        robot = self.robots[token]
        kind = returns.simulated_type(type(robot))
        target = saved if saved is not None else self.states[token]
        # the copy is reset to the grader's state unless it still holds it (saves mj_forward)
        if not kind.same_state(kind.state(robot), target):
            kind.apply_state(robot, target)
        self.states[token] = target
        if added is not None:
            vars(robot).update(added)
        return robot

    def forget(self, tokens) -> None:
        """Drop the copies of the robots and send-once objects of ``tokens``."""
        for token in tokens:
            robot = self.robots.pop(token, None)
            self.tokens.pop(id(robot), None)
            self.states.pop(token, None)
            self.once.pop(token, None)

    def snapshot(self, args: tuple, kwargs: dict) -> dict:
        """What the call may change, by slot: the bytes of each numeric array argument, and
        the state of each robot argument (a robot of the grader's holds the state it was sent)."""
        import numpy as np

        saved = {}
        for slot, value in _slots(args, kwargs):
            if type(value) is np.ndarray and value.dtype.kind in "biufc":
                saved[slot] = (value.shape, value.dtype, value.tobytes())
            elif (kind := returns.simulated_type(type(value))) is not None:
                token = self.tokens.get(id(value))
                if self.robots.get(token) is not value:
                    token = None  # not a copy of the grader's robot
                known = self.states.get(token) if token is not None else None
                saved[slot] = (token, known or kind.state(value))
        return saved

    def effects(self, before: dict, args: tuple, kwargs: dict) -> list:
        """``[[slot, "array", new contents] | [slot, "robot", vector, time, timestep], ...]``
        for the arguments the call changed (a slot is a position or a keyword); a robot of the
        grader's that changed keeps its new state as the one the grader holds (the grader
        applies the same), so that the next call does not reset it."""
        import numpy as np

        changed = []
        for slot, value in _slots(args, kwargs):
            old = before.get(slot)
            if old is None:
                continue
            if type(value) is np.ndarray:
                shape, dtype, data = old
                if value.shape == shape and value.dtype == dtype and value.tobytes() != data:
                    changed.append([slot, "array", value])
            elif (kind := returns.simulated_type(type(value))) is not None:
                token, state = old
                now = kind.state(value)
                if not kind.same_state(now, state):
                    changed.append([slot, "robot", now["vector"], now["time"], now["timestep"]])
                    if token is not None:
                        self.states[token] = now
        return changed


def _slots(args: tuple, kwargs: dict):
    yield from enumerate(args)
    yield from kwargs.items()

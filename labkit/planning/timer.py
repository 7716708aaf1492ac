"""Calls of a problem's collision tests and the seconds spent in them: :class:`CollisionTimer`.

:meth:`CollisionTimer.wrap` returns a function that calls the one it wraps and adds one to
``calls`` and its wall time (``time.perf_counter`` before and after, also when it raises) to
``seconds``. :meth:`PlanningProblem.timed_collisions
<labkit.planning.problem.PlanningProblem.timed_collisions>` puts such wrappers in place of a
problem's collision tests for the length of a ``with`` block and then restores them.

Why wrap the tests, not the planner: every check a planner makes goes through the problem,
so :func:`~labkit.planning.stats.collision_profile` measures any planner, a student's
included, without changing it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["CollisionTimer"]


@dataclass
class CollisionTimer:
    """Calls of a problem's collision tests and the seconds spent in them."""

    calls: int = 0
    seconds: float = 0.0

    def wrap(self, function: Callable) -> Callable:
        """``function``, counted and timed into this timer."""

        def timed(*args, **kwargs):
            self.calls += 1
            started = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - started

        return timed

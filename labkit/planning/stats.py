"""What collision checking costs a planner: calls, configurations and the share of the time.

:func:`collision_profile` runs one plan and times every collision test the
:class:`~labkit.planning.PlanningProblem` makes on the planner's behalf, for
the notebook's "where does the time go" measurement::

    profile = collision_profile(problem, planning.rrt, np.random.default_rng(0))
    print(profile)  # 1444 edge checks, 9120 configurations in 2210 calls: 81 % of 0.15 s
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from labkit.planning import PlanningProblem

__all__ = ["CollisionProfile", "collision_profile"]


@dataclass(frozen=True)
class CollisionProfile:
    """One plan's collision checking: counts, times and the planner's result."""

    #: calls of the problem's collision function (one call tests a batch)
    calls: int
    #: configurations checked (``problem.checks``)
    checks: int
    #: segments checked (``problem.edge_checks``)
    edge_checks: int
    #: seconds spent inside the collision function
    collision_time: float
    #: seconds the whole plan took
    total_time: float
    #: what the planner returned
    result: Any = None

    @property
    def share(self) -> float:
        """Fraction of the plan's time spent in collision tests."""
        return self.collision_time / self.total_time if self.total_time > 0 else 0.0

    def __str__(self) -> str:
        return (
            f"{self.edge_checks} edge checks, {self.checks} configurations in {self.calls} "
            f"calls: {100 * self.share:.0f} % of {self.total_time:.3g} s"
        )


def collision_profile(
    problem: PlanningProblem, plan: Callable[..., Any], *args, **kwargs
) -> CollisionProfile:
    """Run ``plan(problem, *args, **kwargs)`` once and measure its collision checking.

    The problem's counters are reset first. Its collision functions are
    wrapped for the duration of the call (and restored afterwards, also when
    the planner raises), so any planner that uses the problem's methods is
    measured without changes.
    """
    if not isinstance(problem, PlanningProblem):
        raise TypeError(f"problem must be a PlanningProblem, got {type(problem).__name__}")
    problem.reset_counters()
    started = time.perf_counter()
    with problem.timed_collisions() as timer:
        try:
            result = plan(problem, *args, **kwargs)
        finally:
            total = time.perf_counter() - started
    return CollisionProfile(
        timer.calls, problem.checks, problem.edge_checks, timer.seconds, total, result
    )

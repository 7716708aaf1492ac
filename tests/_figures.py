# labkit: instructor-only
# (only view tests use it, and they are instructor-only)
"""What the view tests share: what they read back from a figure (notebook 03's views) and a
stand-in tree planner (the planning views and the plot helpers)."""

from __future__ import annotations

import numpy as np

from labkit.planning import Path


def lines(ax, style: str = "-"):
    """The lines of ``ax`` drawn in ``style`` ("-" solid, "--" dashed, ":" dotted)."""
    return [line for line in ax.lines if line.get_linestyle() == style]


def straight_tree(problem, rng, step_size=0.5):
    """A tree planner for tests: a chain of nodes ``step_size`` apart from start to goal."""
    gap = np.linalg.norm(problem.goal - problem.start)
    steps = int(np.ceil(gap / step_size))
    nodes = np.linspace(problem.start, problem.goal, steps + 1)
    stats = {"nodes": nodes, "parents": np.arange(-1, steps), "time": 0.002, "seed": rng}
    return Path(nodes, stats)

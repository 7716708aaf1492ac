# labkit: instructor-only
# (only the viz tests of notebook 03's figures use it, and they are instructor-only)
"""What the viz tests read back from a figure (imported by tests/test_viz_trajectories.py and
tests/test_viz_planar_optimisation.py)."""

from __future__ import annotations


def lines(ax, style: str = "-"):
    """The lines of ``ax`` drawn in ``style`` ("-" solid, "--" dashed, ":" dotted)."""
    return [line for line in ax.lines if line.get_linestyle() == style]

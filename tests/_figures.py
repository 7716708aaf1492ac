# labkit: instructor-only
# (only the view tests of notebook 03's figures use it, and they are instructor-only)
"""What the view tests read back from a figure (imported by
tests/test_trajopt_views_trajectories.py and tests/test_trajopt_views_planar.py)."""

from __future__ import annotations


def lines(ax, style: str = "-"):
    """The lines of ``ax`` drawn in ``style`` ("-" solid, "--" dashed, ":" dotted)."""
    return [line for line in ax.lines if line.get_linestyle() == style]

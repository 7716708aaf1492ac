"""A planner's answer, and how it crosses from the student worker to the grader."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from labkit.returns import register_return_type

__all__ = ["Path"]


@dataclass
class Path:
    """A planner's answer: ``waypoints`` (N, dof) from start to goal, and ``stats``.

    ``stats`` is free-form, e.g. ``{"iterations": 812, "nodes": 240,
    "checks": 5120, "time": 0.31}``.
    """

    waypoints: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        try:
            self.waypoints = np.array(self.waypoints, dtype=float)
        except (TypeError, ValueError) as error:
            raise TypeError(
                f"Path.waypoints must be an (N, dof) array of numbers, got {self.waypoints!r}"
            ) from error

    def length(self) -> float:
        """``Σ_k ‖w_{k+1} - w_k‖``."""
        waypoints = np.asarray(self.waypoints, dtype=float)
        if len(waypoints) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())

    def resampled(self, step: float) -> np.ndarray:
        """Configurations (M, dof) along the path, equally spaced by arc length, ``<= step`` apart.

        The waypoints' polyline is sampled at ``M = ceil(length / step) + 1``
        arc lengths, e.g. for a video at constant joint speed.
        """
        if not step > 0:
            raise ValueError(f"step must be positive, got {step!r}")
        waypoints = np.asarray(self.waypoints, dtype=float)
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(waypoints, axis=0), axis=1))])
        if arc[-1] == 0:
            return waypoints[:1].copy()
        samples = np.linspace(0.0, arc[-1], math.ceil(arc[-1] / step) + 1)
        return np.stack([np.interp(samples, arc, column) for column in waypoints.T], axis=1)


def _path_from_plain(waypoints, stats) -> Path:
    """A :class:`Path` rebuilt from what crossed the wire (checked: arrays and a dict)."""
    if not isinstance(waypoints, np.ndarray) or not isinstance(stats, dict):
        raise TypeError("a Path is a waypoint array and a stats dict")
    return Path(waypoints=waypoints, stats=stats)


register_return_type(
    Path,
    "path",
    lambda path: (
        np.asarray(path.waypoints, dtype=float),
        path.stats if isinstance(path.stats, dict) else {},
    ),
    _path_from_plain,
)

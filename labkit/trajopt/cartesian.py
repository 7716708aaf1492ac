"""Cartesian straight-line motion: targets along the line, the pose error, manipulability, and
the result of following a line with inverse kinematics.

A straight line of the hand from ``x_0`` to ``x_goal`` at fixed orientation ``R_0`` is the
targets ``x_k = x_0 + (k / K)(x_goal − x_0)``, k = 0 … K. Following it means solving inverse
kinematics at every target, warm-started from the previous solution, so consecutive
configurations stay close. The 6-D pose error of the hand at ``q`` is

    e(q) = [x_k − x(q);  ½ Σ_i r_i(q) × r_i*]

(``r_i`` the columns of the hand's rotation, ``r_i*`` those of the target rotation: the
rotation error is zero when they agree and, for small errors, is the rotation vector that
takes ``R(q)`` to ``R*``), and one damped least-squares step is
``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` with ``J`` the (6, 7) Jacobian of the ``ee`` site. Where the
line leaves the workspace, or passes a singularity (where ``J`` loses rank and the
manipulability ``w = √det(J Jᵀ)`` drops to zero), the error stops shrinking: the follower
must say so rather than return configurations off the line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.returns import register_return_type
from labkit.validation import whole

__all__ = ["CartesianLine", "line_targets", "manipulability", "pose_error"]


def line_targets(x_start, x_goal, steps: int) -> np.ndarray:
    """(steps + 1, 3) evenly spaced points from ``x_start`` to ``x_goal``."""
    a, b = np.asarray(x_start, dtype=float), np.asarray(x_goal, dtype=float)
    if a.shape != (3,) or b.shape != (3,) or not np.all(np.isfinite([a, b])):
        raise ValueError(
            f"x_start and x_goal must be 3 finite numbers, got {x_start!r}, {x_goal!r}"
        )
    t = np.linspace(0.0, 1.0, whole(steps, "steps") + 1)[:, None]
    return a + t * (b - a)


def pose_error(arm, q, position, rotation) -> np.ndarray:
    """(6,) the error ``[x* − x(q); ½ Σ_i r_i(q) × r_i*]`` of the ``ee`` site at ``q`` from the
    pose (``position`` (3,), ``rotation`` (3, 3)), in the world frame (module docstring)."""
    x, r = arm.fk(q)
    target = np.asarray(rotation, dtype=float)
    if target.shape != (3, 3):
        raise ValueError(f"rotation must be a (3, 3) matrix, got shape {target.shape}")
    turn = 0.5 * np.cross(r.T, target.T).sum(axis=0)
    return np.concatenate([np.asarray(position, dtype=float) - x, turn])


def manipulability(arm, q) -> float:
    """Yoshikawa's manipulability ``√det(J Jᵀ)`` of the (6, 7) ``ee`` Jacobian at ``q``: the
    volume of the ellipsoid of hand velocities that unit joint speeds reach; 0 at a
    singularity."""
    jac = arm.jacobian(q)
    return float(np.sqrt(max(np.linalg.det(jac @ jac.T), 0.0)))


@dataclass(frozen=True, eq=False)
class CartesianLine:
    """What following a straight line gave.

    - ``targets`` (K + 1, 3): the points of the line;
    - ``configurations`` (M, 7): the joint angles found for targets 0 … M − 1 (M ≤ K + 1),
      each within the tolerance of its target at the start's orientation;
    - ``complete``: whether every target was reached (M = K + 1);
    - ``reason``: why the line stops where it is not complete (empty when complete).
    """

    targets: np.ndarray
    configurations: np.ndarray
    complete: bool
    reason: str = ""

    def __post_init__(self):
        targets = np.array(self.targets, dtype=float)
        configurations = np.array(self.configurations, dtype=float).reshape(-1, 7)
        if targets.ndim != 2 or targets.shape[1] != 3:
            raise ValueError(f"targets must be (K + 1, 3), got shape {targets.shape}")
        if len(configurations) > len(targets):
            raise ValueError(
                f"{len(configurations)} configurations for {len(targets)} targets: at most one each"
            )
        if bool(self.complete) != (len(configurations) == len(targets)):
            raise ValueError(
                f"complete={self.complete!r} but {len(configurations)} of {len(targets)} targets "
                "have a configuration"
            )
        if not self.complete and not str(self.reason).strip():
            raise ValueError("an incomplete line needs a reason (why it stops)")
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "configurations", configurations)
        object.__setattr__(self, "complete", bool(self.complete))
        object.__setattr__(self, "reason", str(self.reason))


def _line_from_plain(targets, configurations, complete, reason) -> CartesianLine:
    if not (isinstance(targets, np.ndarray) and isinstance(configurations, np.ndarray)):
        raise TypeError("a CartesianLine holds arrays of targets and configurations")
    if not isinstance(complete, bool) or not isinstance(reason, str):
        raise TypeError("a CartesianLine's complete is a bool and its reason a string")
    return CartesianLine(targets, configurations, complete, reason)


register_return_type(
    CartesianLine,
    "cartesian_line",
    lambda line: (line.targets, line.configurations, line.complete, line.reason),
    _line_from_plain,
)

"""Inverse kinematics for setting up poses (damped least squares, position only)."""

from __future__ import annotations

import numpy as np

from labkit.robots.arm import FrankaArm

__all__ = ["inverse_kinematics"]


def inverse_kinematics(
    arm: FrankaArm, x_goal, q0=None, iterations: int = 200, damping: float = 1e-2
) -> np.ndarray:
    """Joint angles that put the end effector at ``x_goal`` (position only), from ``q0``.

    Damped least squares, ``q ← clip(q + Jᵀ(J Jᵀ + λ² I)⁻¹ (x_goal - x(q)))``
    within the joint limits; collisions are ignored. For setting up start
    poses, not a controller.
    """
    x_goal = np.asarray(x_goal, dtype=float)
    if x_goal.shape != (3,) or not np.all(np.isfinite(x_goal)):
        raise ValueError(f"x_goal must be 3 finite numbers, got {x_goal!r}")
    q = arm.check_q(arm.home if q0 is None else q0).copy()
    for _ in range(iterations):
        error = x_goal - arm.fk(q)[0]
        if np.linalg.norm(error) < 1e-6:
            break
        jac = arm.jacobian(q)[:3]
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(3), error)
        q = np.clip(q + step, arm.lower, arm.upper)
    return q

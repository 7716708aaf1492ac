"""What a plan must satisfy, recomputed from its numbers: the contact physics, checked.

:func:`check_plan` measures every constraint of the transcription on a returned
:class:`~labkit.cito.plan.Plan` with numpy, apart from the optimiser's own rows: the
dynamics residual under a given step function (the grader passes its own integrator), the
friction pyramid, the force bounds, non-penetration, the kinematic boxes and the terminal
constraint, and the complementarity residual max f^N φ with the sliding of loaded feet
(the residuals refinement drives to zero and discovery only discourages).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from labkit.cito.boxes import KinematicBoxes
from labkit.cito.model import SrbModel
from labkit.cito.plan import LEGS, Plan
from labkit.cito.task import BODY_CLEARANCE, Task

__all__ = ["PlanCheck", "check_plan"]


@dataclass(frozen=True)
class PlanCheck:
    """The worst violation of each constraint (0 where it holds) and where it is:
    ``dynamics`` max |x(k + 1) − step(x(k), u(k))| (state units), ``friction`` (N) by how
    much |f^x| or |f^y| exceeds μ f^N, ``force_bounds`` (N) below 0 or above f_max,
    ``penetration`` (m) max −φ, ``boxes`` (m) max distance outside a kinematic box,
    ``terminal`` max |A x(N) − b|, ``complementarity`` (N·m) max f^N(k) φ(x(k + 1)),
    ``sliding`` (m/s) the fastest tangential speed of a foot carrying more than ``load`` N,
    ``obstacles`` (m) how far the CoM or a foot comes inside an obstacle's clearance.
    ``where`` maps each name to (interval or knot, leg) of its worst value."""

    dynamics: float
    friction: float
    force_bounds: float
    penetration: float
    boxes: float
    terminal: float
    complementarity: float
    sliding: float
    obstacles: float
    where: dict

    def describe(self, name: str) -> str:
        """'interval 3, foot RF' for the worst value of ``name``."""
        k, leg = self.where[name]
        return f"{'knot' if name in ('penetration', 'boxes', 'obstacles') else 'interval'} {k}, foot {leg}"


def _worst(values: np.ndarray) -> tuple[float, tuple[int, str]]:
    """max(0, max of ``values`` (K, 4)) and its (k, leg)."""
    k, i = np.unravel_index(int(np.argmax(values)), values.shape)
    return max(0.0, float(values[k, i])), (int(k), LEGS[int(i)])


def check_plan(
    plan: Plan,
    task: Task,
    model: SrbModel,
    step: Callable,
    *,
    boxes: KinematicBoxes | None = None,
    load: float = 5.0,
) -> PlanCheck:
    """The :class:`PlanCheck` of ``plan`` for ``task``, the dynamics by ``step(model, x, u,
    dt)`` (numpy)."""
    if not isinstance(plan, Plan):
        raise TypeError(f"plan must be a labkit.cito Plan, got {type(plan).__name__}")
    if plan.knots != task.knots or not np.isclose(plan.dt, task.dt):
        raise ValueError(
            f"the plan has N = {plan.knots}, dt = {plan.dt:g}; the task N = {task.knots}, "
            f"dt = {task.dt:g}"
        )
    boxes = KinematicBoxes.from_quadruped(model) if boxes is None else boxes
    states, inputs = plan.states, plan.inputs
    where = {}
    residual = np.zeros((plan.knots, 4))
    for k in range(plan.knots):
        stepped = np.asarray(step(model, states[k], inputs[k], plan.dt), float).reshape(-1)
        residual[k, :] = np.max(np.abs(stepped - states[k + 1]))
    dynamics, where["dynamics"] = _worst(residual)
    where["dynamics"] = (where["dynamics"][0], "all")
    forces = plan.forces
    normal = forces[:, :, 2]
    excess = np.maximum(np.abs(forces[:, :, 0]), np.abs(forces[:, :, 1])) - task.mu * normal
    friction, where["friction"] = _worst(excess)
    bounds, where["force_bounds"] = _worst(np.maximum(-normal, normal - task.force_max))
    gaps = np.array([task.terrain.gaps(s, model.foot_radius) for s in states])
    penetration, where["penetration"] = _worst(-gaps)
    box, where["boxes"] = _worst(boxes.outside(states))
    terminal = float(np.max(np.abs(task.terminal_residual(states[-1]))))
    where["terminal"] = (plan.knots, "all")
    product = normal * gaps[1:]
    complementarity, where["complementarity"] = _worst(np.abs(product))
    speed = np.linalg.norm(plan.foot_velocities[1:, :, 0:2], axis=2)
    sliding, where["sliding"] = _worst(np.where(normal > load, speed, 0.0))
    inside = np.zeros((plan.knots + 1, 4))
    for ox, oy, radius in task.obstacles:
        feet = np.linalg.norm(plan.feet[:, :, 0:2] - [ox, oy], axis=2)
        body = np.linalg.norm(plan.com[:, 0:2] - [ox, oy], axis=1)
        inside = np.maximum(inside, radius - feet)
        inside = np.maximum(inside, (radius + BODY_CLEARANCE - body)[:, None])
    obstacles, where["obstacles"] = _worst(inside)
    return PlanCheck(
        dynamics=dynamics,
        friction=friction,
        force_bounds=bounds,
        penetration=penetration,
        boxes=box,
        terminal=terminal,
        complementarity=complementarity,
        sliding=sliding,
        obstacles=obstacles,
        where=where,
    )

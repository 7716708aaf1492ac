"""Closed loops in the plane: a point robot and a unicycle driven by a 2-D potential field.

* :func:`simulate_point` — a point commanded by the field either as a velocity
  (``ṗ = F(p)``) or as a force on a unit mass with damping (``p̈ = F(p) - B ṗ``).
* :func:`simulate_unicycle` — a wheeled robot ``q = (x, y, θ)`` that cannot slide
  sideways: the field, plus a term that turns it towards the field, projected onto its
  rolling constraint ``A(q) q̇ = 0``.

The field, the projection and the constraint are passed in (the notebook passes the
student's ``field_2d``, ``project_onto_constraints`` and ``unicycle_constraint``), so these
loops only integrate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from labkit.validation import as_array, positive, whole

__all__ = ["POINT_MODES", "UnicycleRun", "simulate_point", "simulate_unicycle"]

#: how :func:`simulate_point` uses the field
POINT_MODES = ("velocity", "force")

Field = Callable[[np.ndarray], np.ndarray]


def simulate_point(
    field: Field,
    start,
    *,
    mode: str = "velocity",
    damping: float = 0.0,
    seconds: float = 20.0,
    dt: float = 0.01,
) -> np.ndarray:
    r"""The path (T + 1, 2) of a point driven by ``field`` for ``seconds``, ``start`` first.

    * ``mode="velocity"``: :math:`\dot p = F(p)`, so :math:`p_{k+1} = p_k + \Delta t\, F(p_k)`
      — a first-order system, it needs no damping;
    * ``mode="force"``: a unit mass, :math:`\ddot p = F(p) - B\dot p`, by semi-implicit Euler
      (:math:`v_{k+1} = v_k + \Delta t\,(F(p_k) - B v_k)`, then
      :math:`p_{k+1} = p_k + \Delta t\, v_{k+1}`), starting at rest. ``damping`` is
      :math:`B`; a negative :math:`B` is the wrong-signed :math:`u = F + |B|\dot q` of some
      slides, which feeds energy in.
    """
    if mode not in POINT_MODES:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(POINT_MODES)}")
    seconds, dt = positive(seconds, "seconds"), positive(dt, "dt")
    if not math.isfinite(damping):
        raise ValueError(f"damping must be a finite number, got {damping!r}")
    p, v = as_array(start, "start", (2,)), np.zeros(2)
    trace = [p.copy()]
    for _ in range(int(round(seconds / dt))):
        force = np.asarray(field(p), dtype=float).reshape(2)
        v = force if mode == "velocity" else v + dt * (force - damping * v)
        p = p + dt * v
        trace.append(p)
    return np.array(trace)


@dataclass(frozen=True)
class UnicycleRun:
    """The states (T + 1, 3) of a unicycle run, and ``|A(q) q̇|`` (T,) at every step."""

    states: np.ndarray
    residuals: np.ndarray

    @property
    def positions(self) -> np.ndarray:
        return self.states[:, :2]


def simulate_unicycle(
    field: Field,
    project: Callable[[np.ndarray, np.ndarray], np.ndarray],
    constraint: Callable[[np.ndarray], np.ndarray],
    start,
    *,
    steps: int = 1500,
    dt: float = 0.02,
    turn_gain: float = 3.0,
) -> UnicycleRun:
    r"""A unicycle ``q = (x, y, θ)`` following a 2-D field without sliding sideways.

    At every step, with :math:`F = ` ``field(q[:2])`` (it has no :math:`\theta` part) and
    :math:`A = ` ``constraint(q)``:

    .. math:: \dot q = \operatorname{project}\big(A,\ (F_x,\ F_y,\ k_\theta\,
        \operatorname{wrap}(\operatorname{atan2}(F_y, F_x) - \theta))\big), \qquad
        q \leftarrow q + \Delta t\, \dot q

    The turning term (:math:`k_\theta` = ``turn_gain``) points the wheel along the field;
    the projection keeps the part of the command the wheel can follow. ``residuals`` records
    :math:`\lvert A(q)\,\dot q\rvert`, which a correct projection keeps at rounding level.
    """
    dt, turn_gain = positive(dt, "dt"), positive(turn_gain, "turn_gain")
    steps = whole(steps, "steps")
    q = as_array(start, "start", (3,))
    states, residuals = [q.copy()], []
    for _ in range(steps):
        force = np.asarray(field(q[:2]), dtype=float).reshape(2)
        heading = math.atan2(force[1], force[0])
        turn = turn_gain * math.remainder(heading - q[2], 2 * math.pi)  # wrapped to (-π, π]
        A = np.asarray(constraint(q), dtype=float)
        qdot = np.asarray(project(A, np.array([force[0], force[1], turn])), dtype=float)
        residuals.append(float(np.abs(A @ qdot).max()))
        q = q + dt * qdot.reshape(3)
        states.append(q)
    return UnicycleRun(np.array(states), np.array(residuals))

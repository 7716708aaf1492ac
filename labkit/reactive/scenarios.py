"""Closed-loop scenarios of the Franka: a set-up described once, run with any controller.

* :class:`Scenario` — where the arm is (scene, extra obstacles, start), where it should go
  (goal, tolerance, duration), what moves (a :class:`~labkit.reactive.loop.SinusoidPath` for
  the mocap obstacle) and how the loop runs (actuation, the Franka's acceleration limits).
* :func:`run_scenario` — loads two arms in the scenario, one simulated and one for the
  controller to query, runs :func:`~labkit.reactive.loop.simulate` and returns a
  :class:`ScenarioRun`: the recorded :class:`~labkit.reactive.loop.Run` (trajectory and
  metrics) with the simulated arm (for videos and
  :func:`~labkit.reactive.loop.clearance_along`).

Why two arms: the controller may move its own arm's mocap obstacle and query distances on
it, while the simulated arm and the loop's clearance measurement stay the grader's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from labkit.reactive.loop import ACCELERATION_LIMITS, Run, SinusoidPath, clearance_along, simulate
from labkit.robots.arm import FrankaArm, load_arm
from labkit.robots.ik import inverse_kinematics
from labkit.robots.scenes import SCENES, Box, Capsule, Sphere
from labkit.validation import as_array

__all__ = ["ACTUATIONS", "Controller", "Scenario", "ScenarioRun", "run_scenario"]

#: how a scenario's arm is actuated; the loop's command follows (velocity or torque)
ACTUATIONS = {"position": "velocity", "torque": "torque"}

#: ``controller(arm, t, q, q̇)`` returns the (7,) command; ``arm`` is the controller's own copy
Controller = Callable[[FrankaArm, float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Scenario:
    """One closed-loop set-up of the Franka (see :func:`run_scenario`).

    The arm starts at rest at ``q0``, or at the inverse kinematics of the end-effector
    position ``start`` (from ``home``), or at ``home``. It should bring the end effector
    within ``tolerance`` of ``goal`` in ``seconds``. ``measured`` names the obstacles the
    clearance is measured to (default: all but the floor). With ``path``, the mocap body
    ``moving_obstacle`` follows it; ``acceleration_limits`` makes the loop enforce the
    Franka's (:data:`~labkit.reactive.loop.ACCELERATION_LIMITS`).
    """

    goal: Sequence[float]
    start: Sequence[float] | None = None
    q0: Sequence[float] | None = None
    scene: str = "table"
    obstacles: tuple[Box | Sphere | Capsule, ...] = ()
    measured: tuple[str, ...] | None = None
    seconds: float = 3.0
    tolerance: float = 0.02
    actuation: str = "position"
    path: SinusoidPath | None = None
    moving_obstacle: str = "moving_obstacle"
    acceleration_limits: bool = False
    name: str = ""

    def __post_init__(self):
        object.__setattr__(self, "goal", as_array(self.goal, "Scenario.goal", (3,)))
        if self.start is not None:
            object.__setattr__(self, "start", as_array(self.start, "Scenario.start", (3,)))
        if self.q0 is not None:
            object.__setattr__(self, "q0", as_array(self.q0, "Scenario.q0", (7,)))
        if self.scene not in SCENES["franka"]:
            raise ValueError(
                f"unknown scene {self.scene!r}; valid scenes: {', '.join(SCENES['franka'])}"
            )
        if self.actuation not in ACTUATIONS:
            raise ValueError(
                f"unknown actuation {self.actuation!r}; valid: {', '.join(ACTUATIONS)}"
            )
        for name in ("seconds", "tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"Scenario.{name} must be a positive number, got {value!r}")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        if self.measured is not None:
            measured = (self.measured,) if isinstance(self.measured, str) else self.measured
            object.__setattr__(self, "measured", tuple(measured))

    @property
    def mode(self) -> str:
        """The command the controller returns: ``"velocity"`` or ``"torque"``."""
        return ACTUATIONS[self.actuation]

    def load(self) -> FrankaArm:
        """A fresh arm in this scenario's scene, obstacles and actuation."""
        return load_arm(self.scene, list(self.obstacles), actuation=self.actuation)

    def start_configuration(self, arm: FrankaArm) -> np.ndarray:
        """``q0``, else the inverse kinematics of ``start`` from ``arm.home``, else ``arm.home``."""
        if self.q0 is not None:
            return self.q0.copy()
        if self.start is not None:
            return inverse_kinematics(arm, self.start)
        return arm.home.copy()


@dataclass
class ScenarioRun:
    """What :func:`run_scenario` recorded: the run, its scenario and the simulated arm.

    ``arm`` was advanced by the run (its state is the last one): pass it to
    ``render.run_video(result.arm, result.run)`` or
    :func:`~labkit.reactive.loop.clearance_along`.
    """

    scenario: Scenario
    run: Run
    arm: FrankaArm

    @property
    def reached(self) -> bool:
        return self.run.reached

    @property
    def min_clearance(self) -> float:
        return self.run.min_clearance

    @property
    def time_to_goal(self) -> float:
        return self.run.time_to_goal

    @property
    def stalled(self) -> bool:
        return self.run.stalled

    def clearance_to(
        self, obstacles: Sequence[str], every: int = 5
    ) -> tuple[np.ndarray, np.ndarray]:
        """Times and clearances (m, up to 1 m) to the named ``obstacles`` only, every ``every``
        recorded steps (:func:`~labkit.reactive.loop.clearance_along` on ``arm``)."""
        return clearance_along(self.arm, self.run, list(obstacles), every=every)

    def describe(self, label: str | None = None) -> str:
        """One line: reached, time to the goal, distance left, minimum clearance, stalled."""
        s = self.run.summary()
        label = self.scenario.name if label is None else label
        return (
            f"{label:12s} reached: {s['reached']!s:5s}  time to goal: {s['time_to_goal']:4.2f} s  "
            f"left: {s['final_error'] * 1000:5.1f} mm  min clearance: "
            f"{s['min_clearance'] * 1000:5.1f} mm  stalled: {s['stalled']}"
        )


def run_scenario(
    scenario: Scenario,
    controller: Controller,
    seconds: float | None = None,
    record_every: int = 1,
) -> ScenarioRun:
    """Run ``controller`` in closed loop in ``scenario`` for ``seconds`` (default its own).

    Two arms are loaded in the scenario: the simulated one, stepped by
    :func:`~labkit.reactive.loop.simulate` at 1 kHz with its own clearance measurement, and
    the controller's copy, passed as ``controller(arm, t, q, q̇)`` every step (it may query
    it and move its mocap obstacle; the simulation never reads it). The moving obstacle, if
    any, follows ``scenario.path`` in the simulation; a controller that needs to know where
    it is reads ``scenario.path`` itself.
    """
    if not callable(controller):
        raise ValueError(
            f"controller must be a function controller(arm, t, q, qd), got {controller!r}"
        )
    sim, mine = scenario.load(), scenario.load()
    q0 = scenario.start_configuration(sim)

    def loop(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return controller(mine, t, q, qd)

    run = simulate(
        sim,
        loop,
        scenario.seconds if seconds is None else seconds,
        scenario.goal,
        mode=scenario.mode,
        q0=q0,
        obstacles=None if scenario.measured is None else list(scenario.measured),
        tolerance=scenario.tolerance,
        path=scenario.path,
        moving_obstacle=scenario.moving_obstacle,
        record_every=record_every,
        acceleration_limits=ACCELERATION_LIMITS if scenario.acceleration_limits else None,
    )
    return ScenarioRun(scenario, run, sim)

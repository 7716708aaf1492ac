"""Reactive control on the Franka: proximity queries, a 1 kHz closed loop, and its metrics.

A reactive controller maps the *sensed* state to a command at every control
period (1 ms on the real Franka). This module gives it what it senses and
measures what it does; the potentials and controllers themselves are the
student's (``solutions/potential_fields.py``).

* :func:`closest_points` — for every robot geom and obstacle geom closer than
  an influence distance ``Q*``: the signed distance ``D`` (MuJoCo's
  ``mj_geomDistance``), the witness points, the unit gradient
  ``∇_p D = (p_robot - p_obstacle) / ‖p_robot - p_obstacle‖`` of the distance
  with respect to the robot witness point, and the (3, 7) Jacobian ``J_p(q)``
  of that point (``mj_jac``), so that a force ``f`` there acts on the joints as
  ``τ = J_pᵀ(q) f``. One kinematics pass serves every pair.
* :class:`SinusoidPath` — a known obstacle path ``c + a sin(2π t / T + φ)`` and
  its velocity, for the moving (mocap) obstacle.
* :func:`simulate` — the closed loop: MuJoCo at its 1 kHz time step, the
  controller called every step with ``(t, q, q̇)``; a velocity command is
  integrated into the position servos' reference, a torque command is applied
  directly. The loop measures the clearance itself, with its own ``MjData``,
  so nothing the controller returns is trusted.
* :class:`Run` — what the loop recorded, and the metrics: success (the goal
  reached within a tolerance and a time), minimum clearance over the run, time
  to goal, stall detection (a local minimum: the end effector stopped away from
  the goal).

* :class:`Scenario` and :func:`run_scenario` — a closed-loop set-up described once
  (scene, obstacles, start, goal, moving obstacle, limits) and run with any controller,
  returning a :class:`ScenarioRun` (the run and the simulated arm).
* :func:`simulate_point`, :func:`simulate_unicycle` — the 2-D closed loops of a point
  and a wheeled robot driven by a planar field.
* :class:`Crossing`, :func:`random_crossing`, :func:`plan`, :func:`planned_waypoints` —
  the control architecture: an environment model, a global planner's path, and the
  reactive layer that follows it past a ball the planner did not know.

The pieces: :mod:`~labkit.reactive.proximity` (what the controller senses),
:mod:`~labkit.reactive.loop` (the closed loop and its metrics),
:mod:`~labkit.reactive.scenarios`, :mod:`~labkit.reactive.planar`,
:mod:`~labkit.reactive.architecture`, and
:func:`~labkit.robots.ik.inverse_kinematics` for start poses.
"""

from labkit.reactive import architecture
from labkit.reactive.architecture import Crossing, plan, planned_waypoints, random_crossing
from labkit.reactive.loop import (
    ACCELERATION_LIMITS,
    MODES,
    ClearanceMonitor,
    Run,
    SinusoidPath,
    clearance_along,
    detect_stall,
    simulate,
)
from labkit.reactive.planar import UnicycleRun, simulate_point, simulate_unicycle
from labkit.reactive.proximity import Proximity, closest_points, robot_link_geoms
from labkit.reactive.scenarios import Scenario, ScenarioRun, run_scenario
from labkit.robots.ik import inverse_kinematics

__all__ = [
    "ACCELERATION_LIMITS",
    "MODES",
    "ClearanceMonitor",
    "Crossing",
    "Proximity",
    "Run",
    "Scenario",
    "ScenarioRun",
    "SinusoidPath",
    "UnicycleRun",
    "architecture",
    "clearance_along",
    "closest_points",
    "detect_stall",
    "inverse_kinematics",
    "plan",
    "planned_waypoints",
    "random_crossing",
    "robot_link_geoms",
    "run_scenario",
    "simulate",
    "simulate_point",
    "simulate_unicycle",
]

"""Contact-implicit trajectory optimisation of the quadruped (notebook 06), the library part.

- :mod:`~labkit.cito.model` — :class:`SrbModel`, the quadruped as one rigid body (mass,
  inertia, the stand's feet), and the Z-Y-X rotations for numpy and CasADi;
- :mod:`~labkit.cito.free_body` — the same body in MuJoCo, to check hand-written SRB dynamics
  against a physics engine (:func:`free_body_acceleration` at an instant), and :func:`hop`, a
  push and a flight stepped both ways;
- :mod:`~labkit.cito.plan` — :class:`Plan`, a motion of the body: states and inputs at knots;
- :mod:`~labkit.cito.terrain`, :mod:`~labkit.cito.boxes`, :mod:`~labkit.cito.task` — the
  ground and the gaps φ, the kinematic boxes Ψ of the feet, and a task (start, terminal
  constraint A x(N) = b, reference; :func:`walk`, :func:`step_up`, :func:`navigate`);
- :mod:`~labkit.cito.transcription` — the NLP both stages share (dynamics by a given step
  function, boxes, friction pyramid, force bounds, non-penetration, terminal constraint);
- :mod:`~labkit.cito.discovery` — :func:`discover`, the contact-invariant cost from a trivial
  guess; :mod:`~labkit.cito.refinement` — :func:`refine`, big-M complementarity with an ε
  schedule, warm-started;
- :mod:`~labkit.cito.checks` — :func:`check_plan`, every constraint recomputed on a plan;
- :mod:`~labkit.cito.tracking` — :func:`track`, a plan run on the full 12-joint quadruped in
  MuJoCo (feet by IK, joint PD, planned forces through Jᵀf, base feedback) → :class:`Tracking`,
  on the task's ground with :func:`scene_robot`;
- :mod:`~labkit.cito.algebra` — cross products, solves and stacking for numpy and CasADi, so
  that the dynamics are written once.
"""

from labkit.cito import algebra
from labkit.cito.boxes import KinematicBoxes
from labkit.cito.checks import PlanCheck, check_plan
from labkit.cito.discovery import DISCOVERY_WEIGHTS, discover
from labkit.cito.free_body import free_body_acceleration, free_body_model, free_body_response
from labkit.cito.hop import Hop, hop
from labkit.cito.model import SrbModel, euler_rates, rotation, rotation_to_euler
from labkit.cito.plan import LEGS, Plan
from labkit.cito.refinement import EPSILONS, BigM, Refinement, refine
from labkit.cito.task import BODY_CLEARANCE, Task, navigate, standing_height, step_up, walk
from labkit.cito.terrain import Terrain
from labkit.cito.tracking import (
    LegKinematics,
    Tracking,
    TrackingGains,
    plan_poses,
    plan_torques,
    scene_robot,
    track,
)
from labkit.cito.transcription import Solve, Transcription

__all__ = [
    "BODY_CLEARANCE",
    "DISCOVERY_WEIGHTS",
    "EPSILONS",
    "BigM",
    "Hop",
    "KinematicBoxes",
    "LEGS",
    "LegKinematics",
    "Plan",
    "PlanCheck",
    "Refinement",
    "Solve",
    "SrbModel",
    "Task",
    "Terrain",
    "Tracking",
    "TrackingGains",
    "Transcription",
    "algebra",
    "check_plan",
    "discover",
    "euler_rates",
    "free_body_acceleration",
    "free_body_model",
    "free_body_response",
    "hop",
    "navigate",
    "plan_poses",
    "plan_torques",
    "refine",
    "rotation",
    "rotation_to_euler",
    "scene_robot",
    "standing_height",
    "step_up",
    "track",
    "walk",
]

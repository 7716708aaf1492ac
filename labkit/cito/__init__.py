"""Contact-implicit trajectory optimisation of the quadruped (notebook 06), the library part.

- :mod:`~labkit.cito.model` — :class:`SrbModel`, the quadruped as one rigid body (mass,
  inertia, the stand's feet), and the Z-Y-X rotations for numpy and CasADi;
- :mod:`~labkit.cito.free_body` — the same body in MuJoCo, to check hand-written SRB dynamics
  against a physics engine (:func:`free_body_acceleration` at an instant), and :func:`hop`, a
  push and a flight stepped both ways;
- :mod:`~labkit.cito.plan` — :class:`Plan`, a motion of the body: states and inputs at knots;
- :mod:`~labkit.cito.algebra` — cross products, solves and stacking for numpy and CasADi, so
  that the dynamics are written once.
"""

from labkit.cito import algebra
from labkit.cito.free_body import free_body_acceleration, free_body_model, free_body_response
from labkit.cito.hop import Hop, hop
from labkit.cito.model import SrbModel, euler_rates, rotation, rotation_to_euler
from labkit.cito.plan import LEGS, Plan

__all__ = [
    "Hop",
    "LEGS",
    "Plan",
    "SrbModel",
    "algebra",
    "euler_rates",
    "free_body_acceleration",
    "free_body_model",
    "free_body_response",
    "hop",
    "rotation",
    "rotation_to_euler",
]

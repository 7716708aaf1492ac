"""Geometry of the Franka for fast, conservative collision checks.

- :mod:`~labkit.geometry.chain` — :class:`KinematicChain`, the arm's bodies and joints
  as plain arrays (shared with symbolic kinematics), and batch forward kinematics;
- :mod:`~labkit.geometry.spheres` — :class:`Spheres`, a covering of every collision
  geom by spheres, with the slack it adds;
- :mod:`~labkit.geometry.distance` — signed distances of spheres to spheres, boxes,
  capsules, planes (vectorised);
- :mod:`~labkit.geometry.contacts` — which geom pairs MuJoCo checks;
- :mod:`~labkit.geometry.obstacles` — :class:`Obstacles`, the scene's geoms as rounded
  boxes, and the grid of lower bounds on their distance;
- :mod:`~labkit.geometry.self_pairs` — the self pairs MuJoCo checks, less those no
  configuration brings together;
- :mod:`~labkit.geometry.edges` — motion bounds and certified edges;
- :mod:`~labkit.geometry.arm_model` — :class:`ArmSphereModel`: batch collision checks,
  clearances, motion bounds and certified edges for a scene;
- :mod:`~labkit.geometry.compiled` — the model's checks and certificate compiled with
  numba (cached next to the file after the first compilation), reading the model's arrays
  as one :class:`~labkit.geometry.sphere_arrays.SphereArrays`;
- :mod:`~labkit.geometry.symbolic` — :class:`SymbolicArm`: the same spheres in CasADi
  (symbolic kinematics, exact distances, trajectories mapped in one call) for trajectory
  optimisation, with its body frames in :mod:`~labkit.geometry.symbolic_kinematics` and
  its distances in :mod:`~labkit.geometry.symbolic_distance`. Loaded on first use: CasADi
  takes 0.2 s to import, and ``import labkit`` does not need it.
"""

from labkit.geometry.arm_model import (
    ArmSphereModel,
    Clearance,
    EdgeCheck,
    Obstacles,
    configurations_near_obstacles,
)
from labkit.geometry.chain import KinematicChain
from labkit.geometry.contacts import body_pair_filtered, collides_with
from labkit.geometry.distance import (
    point_box_sdf,
    segment_distance,
    sphere_box,
    sphere_capsule,
    sphere_plane,
    sphere_rounded_box,
    sphere_sphere,
)
from labkit.geometry.spheres import DEFAULT_SLACK, Spheres, cover_box, cover_capsule

__all__ = [
    "DEFAULT_SLACK",
    "ArmSphereModel",
    "Clearance",
    "ClearanceRows",
    "EdgeCheck",
    "KinematicChain",
    "Obstacles",
    "Spheres",
    "SymbolicArm",
    "body_pair_filtered",
    "collides_with",
    "configurations_near_obstacles",
    "cover_box",
    "cover_capsule",
    "point_box_sdf",
    "segment_distance",
    "sphere_box",
    "sphere_capsule",
    "sphere_plane",
    "sphere_rounded_box",
    "sphere_sphere",
]


def __getattr__(name: str):
    if name in ("ClearanceRows", "SymbolicArm"):
        from labkit.geometry import symbolic

        return getattr(symbolic, name)
    raise AttributeError(f"module 'labkit.geometry' has no attribute {name!r}")

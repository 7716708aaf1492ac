"""The robots and their scenes: one place per robot.

- :mod:`labkit.robots.base` — :class:`Robot`, what both robots share (joints,
  limits, state, pickling, dynamics);
- :mod:`labkit.robots.arm` — the Franka Panda (:func:`load_arm`);
- :mod:`labkit.robots.quadruped` — the ANYmal-like quadruped (:func:`load_quadruped`);
- :mod:`labkit.robots.scenes` — scene composition and the obstacles
  (:class:`Box`, :class:`Sphere`, :class:`Capsule`) added from Python.
"""

from labkit.robots.arm import FrankaArm, load_arm
from labkit.robots.base import Robot
from labkit.robots.quadruped import Quadruped, load_quadruped
from labkit.robots.scenes import Box, Capsule, Sphere

__all__ = [
    "Box",
    "Capsule",
    "FrankaArm",
    "Quadruped",
    "Robot",
    "Sphere",
    "load_arm",
    "load_quadruped",
]

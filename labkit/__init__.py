"""labkit: the helper library of a MuJoCo robotics course lab.

``labkit`` holds what every topic needs (models, robots, rendering, grading);
what a student is asked to write lives in ``exercises/`` (stubs) and
``solutions/`` (reference), reached through :func:`labkit.exercise`.
"""

from labkit import _gl  # noqa: F401  (chooses the rendering backend before mujoco loads)
from labkit.arm import FrankaArm, load_arm
from labkit.grading import check
from labkit.models import Box, Capsule, Sphere
from labkit.quadruped import Quadruped, load_quadruped
from labkit.submission import exercise

__all__ = [
    "Box",
    "Capsule",
    "FrankaArm",
    "Quadruped",
    "Sphere",
    "check",
    "exercise",
    "load_arm",
    "load_quadruped",
]

"""labkit: the helper library of a MuJoCo robotics course lab.

``labkit`` holds what every topic needs (models, robots, rendering); the grader,
:mod:`labkit.grading`, is imported only when something grades (:func:`check`);
what a student is asked to write lives in ``exercises/`` (stubs) and
``solutions/`` (reference), reached through :func:`labkit.exercise`.
"""

# isort: off
from labkit.viz import backend  # noqa: F401  (chooses the rendering backend before mujoco loads)

# isort: on
from labkit.robots import Box, Capsule, FrankaArm, Quadruped, Sphere, load_arm, load_quadruped
from labkit.submission import exercise


def check(topic: str, submission=None) -> None:
    """Grade ``topic`` on its visible tests and print the table and the whole feedback;
    return None, so that a notebook cell shows the table only (the report itself:
    :func:`labkit.grading.grade_topic`). The grader is imported only here: ``import
    labkit`` does not load it."""
    from labkit.grading import check as run_check

    run_check(topic, submission)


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

"""The Franka problems of the planning notebook: a start and a goal per scene, found by IK."""

from __future__ import annotations

from labkit.planning.problem import PlanningProblem
from labkit.robots.arm import FrankaArm

__all__ = ["FRANKA_QUERIES", "franka_problem"]

#: start and goal joint angles of the Franka notebook problems, per scene
FRANKA_QUERIES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    # from beside the pillar (hand down) to its other side, between the boxes and balls
    "table_clutter": (
        (0.158, -0.083, 0.165, -2.08, 0.015, 1.999, 1.102),
        (1.291, -0.731, -1.318, -2.042, -0.719, 1.761, 2.574),
    ),
    # from the lower compartment of the shelf to the middle one, hand pointing in
    "shelf": (
        (-0.126, -0.284, -0.049, -2.264, 2.724, 2.701, 1.153),
        (0.07, -0.06, 0.007, -1.563, -0.849, 3.039, 0.062),
    ),
    # from in front of the wall (hand down) to reaching through its window
    "narrow_passage": (
        (-0.186, -0.639, -0.524, -2.271, -0.305, 1.693, 0.204),
        (-0.672, -0.49, 0.63, -2.243, 2.819, 2.834, 1.376),
    ),
}


def franka_problem(
    scene: str, obstacles=(), resolution: float = 0.05, arm: FrankaArm | None = None
) -> PlanningProblem:
    """The notebook problem of ``scene`` (a key of :data:`FRANKA_QUERIES`) as a PlanningProblem.

    ``obstacles`` are added to the scene (see :func:`labkit.load_arm`); pass
    ``arm`` to reuse an arm already loaded in that scene.
    """
    if scene not in FRANKA_QUERIES:
        raise ValueError(
            f"no Franka query for scene {scene!r}; scenes with queries: {', '.join(FRANKA_QUERIES)}"
        )
    if arm is None:
        from labkit.robots.arm import load_arm

        arm = load_arm(scene, obstacles)
    start, goal = FRANKA_QUERIES[scene]
    return PlanningProblem.from_arm(arm, start, goal, resolution)

"""Planning: problems shared by the 2-D worlds and the Franka arm, paths, the path checker.

A :class:`PlanningProblem` is a box-bounded configuration space with a collision test,
a start and a goal (its module says how segments are checked). Student planners return
a :class:`Path`; the grader calls :func:`verify_path`, which re-checks the path at a
finer resolution than the planner used.

The pieces: :mod:`~labkit.planning.problem` (:class:`PlanningProblem`),
:mod:`~labkit.planning.path` (:class:`Path`), :mod:`~labkit.planning.verify`
(:func:`verify_path`, :func:`planner_problems`), :mod:`~labkit.planning.franka`
(the notebook's Franka queries) and :mod:`~labkit.planning.stats` (what collision
checking costs a plan, timed by :mod:`~labkit.planning.timer`).
"""

from labkit.planning.franka import FRANKA_QUERIES, franka_problem
from labkit.planning.path import Path
from labkit.planning.problem import PlanningProblem
from labkit.planning.verify import planner_problems, verify_path

__all__ = [
    "FRANKA_QUERIES",
    "Path",
    "PlanningProblem",
    "franka_problem",
    "planner_problems",
    "verify_path",
]

"""Trajectory planning and optimisation (notebook 03).

- :mod:`~labkit.trajopt.polynomial` — :class:`Polynomial` and
  :class:`PiecewisePolynomial`: joint-space polynomials evaluated exactly (position,
  velocity, acceleration, jerk);
- :mod:`~labkit.trajopt.cartesian` — straight lines of the hand: targets, the 6-D pose
  error, manipulability, and :class:`CartesianLine` (what following a line gave);
- :mod:`~labkit.trajopt.planar` — the worked 2-D example: :class:`PlanarProblem`, a path of
  points around :class:`Disc` obstacles, its cost, guesses and constraint violations;
- :mod:`~labkit.trajopt.problem` — the Franka's :class:`TrajectoryProblem` (start, a
  :class:`GoalRegion` of hand poses, knots, duration, velocity, torque and torque-rate
  limits) and the discrete trajectory model the optimisers and the grader share;
- :mod:`~labkit.trajopt.verify` — :func:`verify_trajectory`, the grader's re-check (torques
  by ``mj_inverse``, collisions with MuJoCo between the knots);
- :mod:`~labkit.trajopt.report` — :func:`trajectory_report` (peak torque, length, jerk,
  clearance), the numbers that compare trajectories;
- :mod:`~labkit.trajopt.program` — :class:`TrajectoryProgram`, the transcription of a
  problem (cost, every constraint's violation, the ℓ1 merit);
- :mod:`~labkit.trajopt.convex` — SCP's convex step: TrajOpt's convex subproblem
  (:meth:`TrajectoryProgram.convex_step`, :class:`ConvexStep`) and :class:`ScpResult`;
- :mod:`~labkit.trajopt.ipopt` — :func:`solve_ipopt`, IPOPT warm-started on the programme,
  round by round, with :mod:`~labkit.trajopt.ipopt_round` (one round's rows, Jacobian and
  Lagrangian Hessian in numpy) and :mod:`~labkit.trajopt.ipopt_callback` (handed to
  ``nlpsol`` as Callbacks);
- :mod:`~labkit.trajopt.casadi_numpy` — CasADi Functions evaluated on numpy buffers, and
  sparsity patterns and matrices from numpy and scipy;
- :mod:`~labkit.trajopt.franka` — the named Franka problems of the notebook and the graded
  tests (:func:`trajectory_problem`) and their stored RRT-Connect warm starts
  (:func:`warm_start`);
- :mod:`~labkit.trajopt.execute` — :func:`execute`, a trajectory's torques played on the
  torque-actuated arm in MuJoCo, open loop or with feedback, with a payload the plan did
  not know;
- :mod:`~labkit.trajopt.costs` — CHOMP's obstacle cost of the sphere model
  (:class:`ObstacleCost`: value, per knot, gradient) and the smoothness costs and
  :class:`TrajectoryObjective` the grader recomputes;
- :mod:`~labkit.trajopt.dynamics` — :class:`SymbolicDynamics`, the arm's inverse dynamics in
  CasADi, equal to ``mj_inverse`` (for torque constraints in IPOPT), on the links of
  :mod:`~labkit.trajopt.links` (:class:`~labkit.trajopt.links.Links`: the seven links as
  rigid bodies, read from the MuJoCo model).
"""

from labkit.trajopt.cartesian import CartesianLine, line_targets, manipulability, pose_error
from labkit.trajopt.convex import ConvexStep, ScpResult
from labkit.trajopt.costs import (
    ObstacleCost,
    ObstacleTerms,
    TrajectoryObjective,
    obstacle_potential,
    smoothness,
)
from labkit.trajopt.dynamics import SymbolicDynamics
from labkit.trajopt.execute import Execution, execute
from labkit.trajopt.franka import trajectory_problem, warm_start
from labkit.trajopt.ipopt import IpoptResult, solve_ipopt
from labkit.trajopt.planar import Disc, PlanarProblem, offset_disc_problem
from labkit.trajopt.polynomial import PiecewisePolynomial, Polynomial
from labkit.trajopt.problem import (
    GoalRegion,
    TrajectoryProblem,
    finite_differences,
    interval_velocities,
)
from labkit.trajopt.program import TrajectoryProgram
from labkit.trajopt.report import TrajectoryReport, trajectory_report
from labkit.trajopt.verify import verify_trajectory

__all__ = [
    "CartesianLine",
    "ConvexStep",
    "Disc",
    "Execution",
    "GoalRegion",
    "IpoptResult",
    "ObstacleCost",
    "ObstacleTerms",
    "PiecewisePolynomial",
    "PlanarProblem",
    "Polynomial",
    "ScpResult",
    "SymbolicDynamics",
    "TrajectoryObjective",
    "TrajectoryProblem",
    "TrajectoryProgram",
    "TrajectoryReport",
    "execute",
    "finite_differences",
    "interval_velocities",
    "line_targets",
    "manipulability",
    "obstacle_potential",
    "offset_disc_problem",
    "pose_error",
    "smoothness",
    "solve_ipopt",
    "trajectory_problem",
    "trajectory_report",
    "verify_trajectory",
    "warm_start",
]

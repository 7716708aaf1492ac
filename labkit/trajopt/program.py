"""The Franka's trajectory programme: a :class:`TrajectoryProblem` as a nonlinear programme.

:class:`TrajectoryProgram` writes the problem over the knots ``Q`` (N+1, 7) (the discrete
model of :mod:`labkit.trajopt.problem`) as

    minimise    f(Q) = Σ_k ‖q_{k+1} − q_k‖²
    subject to  q_0 = start,  lower ≤ q_k ≤ upper                         (bounds)
                |v_k| ≤ v̄,  |τ_k| ≤ τ̄,  |τ_{k+1} − τ_k| / dt ≤ τ̇̄        (limits)
                p_ee(q_N) in the goal box,  z_ee(q_N) · a ≥ cos θ           (goal)
                c_so(q) ≥ margin at every point q of the checked points    (clearance)

with ``c_so`` the signed distance of sphere ``s`` of the arm's sphere model to obstacle
``o`` (:class:`~labkit.geometry.symbolic.SymbolicArm`'s rows, every sphere–obstacle pair
MuJoCo checks) and the checked points the knots and ``interior`` points of every segment,
``q = (1 − s) q_k + s q_{k+1}``. The limits are met with a small ``tightening`` inside
the problem's (relative ``1e-3`` for velocities, torques and rates, 1 mm for the goal
box, 1 mrad for the cone): solvers meet a constraint to their tolerance, the grader
re-checks with ``mj_inverse`` to a relative 1e-6, and a goal met on its boundary is a
coin toss.

Two solvers use it:

- :func:`~labkit.trajopt.ipopt.solve_ipopt` (:mod:`labkit.trajopt.ipopt`): the programme
  as one ``nlpsol`` (IPOPT, exact Hessians) with only the clearance rows near the current
  guess, more of them round by round;
- the student's SCP (TrajOpt, Schulman et al. 2014) on :meth:`TrajectoryProgram.convex_step`
  (:mod:`labkit.trajopt.convex`) and :meth:`~TrajectoryProgram.merit`, the l1 merit
  ``f(Q) + μ · violation(Q)`` its accept test compares.

Why rows near the guess only: table_clutter has 663 sphere–obstacle rows per point; at
the knots and one midpoint per segment that is 67k constraints, all but a few hundred
metres from active (and :func:`~labkit.trajopt.ipopt.solve_ipopt` hands IPOPT one soft
minimum per point and obstacle of the rows it keeps). Rows further than ``near`` from
``margin`` are left out of a subproblem; a step that violates one of them shows in the
true merit, which the accept test compares, and in IPOPT's next round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import mujoco
import numpy as np
import scipy.sparse as sp

from labkit.geometry.symbolic import SymbolicArm
from labkit.geometry.symbolic_distance import sphere_plane, sphere_rounded_box
from labkit.robots.arm import DOF
from labkit.trajopt.casadi_numpy import _Buffered
from labkit.trajopt.convex import QP_SOLVERS, ConvexStep, convex_step
from labkit.trajopt.dynamics import SymbolicDynamics
from labkit.trajopt.problem import TrajectoryProblem, finite_differences
from labkit.validation import positive

__all__ = ["TrajectoryProgram", "Violations"]


@dataclass(frozen=True)
class Violations:
    """The worst violation of each constraint group at ``Q`` (0 where met), in the group's
    unit: ``start`` (rad), ``joint_limits`` (rad), ``velocity`` (rad/s), ``torque``
    (N·m), ``torque_rate`` (N·m/s), ``goal_box`` (m), ``approach`` (cosine),
    ``clearance`` (m, below ``margin``)."""

    start: float
    joint_limits: float
    velocity: float
    torque: float
    torque_rate: float
    goal_box: float
    approach: float
    clearance: float

    def worst(self) -> float:
        """The largest of them (mixed units: 0 means feasible)."""
        return max(self.__dict__.values())


@dataclass(frozen=True)
class _NumpyRows:
    """Every clearance row of a programme in numpy, its obstacle's numbers per row: the
    rounded boxes' ``φ_box(Rᵀ (c − x)) − rounding − r`` and the planes' ``(c − p)·n − r``
    (:mod:`labkit.geometry.distance`'s formulas, written out per coordinate: numpy's
    reductions over an axis of 3 cost 4 times the arithmetic, measured)."""

    sphere: np.ndarray  # (K,) each row's sphere
    radius: np.ndarray  # (K,)
    box: np.ndarray  # rows on boxes
    pos: np.ndarray  # (Kb, 3)
    rot: np.ndarray  # (Kb, 3, 3)
    half: np.ndarray  # (Kb, 3)
    rounding: np.ndarray  # (Kb,)
    plane: np.ndarray  # rows on planes
    point: np.ndarray  # (Kp, 3)
    normal: np.ndarray  # (Kp, 3)

    @classmethod
    def build(cls, program: TrajectoryProgram, planes: dict) -> _NumpyRows:
        obstacles, o = program.geometry.obstacles, program.row_obstacle
        on_plane = np.isin(o, list(planes))
        box, plane = np.flatnonzero(~on_plane), np.flatnonzero(on_plane)
        point = np.array([planes[k][0] for k in o[plane]]).reshape(-1, 3)
        normal = np.array([planes[k][1] for k in o[plane]]).reshape(-1, 3)
        return cls(
            program.row_sphere,
            program.row_radius,
            box,
            obstacles.pos[o[box]],
            obstacles.rot[o[box]],
            obstacles.half[o[box]],
            obstacles.rounding[o[box]],
            plane,
            point,
            normal,
        )

    def __call__(self, centres: np.ndarray) -> np.ndarray:
        """The rows (M, K) at the sphere centres (M, S, 3) of M configurations."""
        values = np.empty((centres.shape[0], len(self.sphere)))
        c = centres[:, self.sphere[self.box]] - self.pos  # (M, Kb, 3)
        q = [
            np.abs(c[..., 0] * self.rot[:, 0, j] + c[..., 1] * self.rot[:, 1, j]
                   + c[..., 2] * self.rot[:, 2, j]) - self.half[:, j]
            for j in range(3)
        ]  # fmt: skip
        inner = np.maximum(np.maximum(q[0], q[1]), q[2])
        outer = np.sqrt(sum(np.square(np.maximum(u, 0.0)) for u in q))
        values[:, self.box] = outer + np.minimum(inner, 0.0) - self.rounding - self.radius[self.box]
        c = centres[:, self.sphere[self.plane]] - self.point  # (M, Kp, 3)
        values[:, self.plane] = (
            c[..., 0] * self.normal[:, 0] + c[..., 1] * self.normal[:, 1]
            + c[..., 2] * self.normal[:, 2] - self.radius[self.plane]
        )  # fmt: skip
        return values


class TrajectoryProgram:
    """The transcription of a :class:`TrajectoryProblem` over the knots ``Q`` (N+1, 7)
    (module docstring).

    ``margin`` (m): the clearance every sphere keeps at the checked points; ``interior``:
    the fractions ``s`` in (0, 1) of the interior points checked on every segment;
    ``near`` (m): clearance rows within ``margin + near`` at the current ``Q`` are in a
    convex step; ``keep``: torque and torque-rate rows above ``keep`` times their limit
    are in it (the velocity rows, linear, always); ``qp_solver``: one of
    :data:`~labkit.trajopt.convex.QP_SOLVERS`; ``penalise``: ``"violated"`` (default) gives
    slacks to the rows violated at ``Q`` only and keeps the linearisations of the others
    as constraints (``d = 0`` meets them, so the subproblem stays feasible), ``"all"``
    gives every nonlinear row a slack (TrajOpt's plain l1 model). Measured on table_clutter's warm
    start, 15 steps: HiGHS 74 ms a QP with ``"violated"``, 180 ms with ``"all"``; OSQP
    170 and 320 ms, to the same iterates; PIQP (the default) 6 ms on the first of them
    where HiGHS took 117 ms CPU, to the same minimum.
    """

    #: a value once built (its buffers are a cache): a student worker gets it once (26 MB
    #: pickled for table_clutter, 0.2 s to pickle and 0.3 s to unpickle; then by token)
    _send_once = True

    def __init__(
        self,
        problem: TrajectoryProblem,
        margin: float = 0.02,
        interior: tuple[float, ...] = (0.5,),
        near: float = 0.03,
        keep: float = 0.5,
        qp_solver: str = "piqp",
        tightening: float = 1e-3,
        penalise: str = "violated",
    ):
        if not isinstance(problem, TrajectoryProblem):
            raise ValueError(
                f"problem must be a labkit.trajopt.TrajectoryProblem, got {type(problem).__name__}"
            )
        self.problem = problem
        self.margin = positive(margin, "margin", "m")
        self.near = positive(near, "near", "m")
        self.keep = float(keep)
        if not 0 <= self.keep < 1:
            raise ValueError(f"keep must be in [0, 1), got {keep!r}")
        if qp_solver not in QP_SOLVERS:
            raise ValueError(
                f"unknown qp_solver {qp_solver!r}; valid names: {', '.join(QP_SOLVERS)}"
            )
        self.qp_solver = qp_solver
        fractions = np.array(sorted(set(float(s) for s in interior)), dtype=float)
        if np.any((fractions <= 0) | (fractions >= 1)):
            raise ValueError(f"interior fractions must lie in (0, 1), got {list(interior)}")
        self.interior = tuple(fractions.tolist())
        self.tightening = float(tightening)
        if penalise not in ("violated", "all"):
            raise ValueError(f"penalise must be 'violated' or 'all', got {penalise!r}")
        self.penalise = penalise
        if not 0 <= self.tightening < 0.1:
            raise ValueError(f"tightening must be in [0, 0.1), got {tightening!r}")

        self.knots, self.dt = problem.knots, problem.dt
        self._tighten_limits()
        self._checked_points(fractions)
        self.geometry = SymbolicArm.from_arm(problem.arm)
        self.dynamics = SymbolicDynamics.from_arm(problem.arm)
        self.sphere_model = self.geometry.model
        pairs = self.geometry.rows.obstacle_pairs
        self.row_sphere, self.row_obstacle = pairs[:, 0].copy(), pairs[:, 1].copy()
        self.row_radius = self.geometry.spheres.radius[self.row_sphere]
        self.obstacle_count = int(self.row_obstacle.max()) + 1 if len(pairs) else 0
        self._build_functions()

    def _tighten_limits(self) -> None:
        """The limits the programme meets: the problem's, ``tightening`` inside them."""
        problem = self.problem
        scale = 1.0 - self.tightening
        self.velocity_limits = problem.velocity_limits * scale
        self.torque_limits = problem.torque_limits * scale
        self.torque_rate_limits = problem.torque_rate_limits * scale
        goal = problem.goal
        inset = np.minimum(self.tightening, 0.25 * goal.half_extents)  # 1 mm inside
        self.goal_lower, self.goal_upper = goal.lower + inset, goal.upper - inset
        self.goal_axis = goal.unit_axis
        self.goal_cos = (
            None if goal.angle is None else math.cos(max(goal.angle - self.tightening, 0.0))
        )

    def _checked_points(self, fractions: np.ndarray) -> None:
        """The checked points ``(point_a, point_b, point_s)``: the knots, then the interior
        points at ``fractions`` segment by segment."""
        n = self.knots
        knots_idx = np.arange(n + 1)
        seg = np.repeat(np.arange(n), len(fractions))
        frac = np.tile(fractions, n)
        self.point_a = np.concatenate([knots_idx, seg])
        self.point_b = np.concatenate([knots_idx, seg + 1])
        self.point_s = np.concatenate([np.zeros(n + 1), frac])
        self.points = len(self.point_a)

    # ------------------------------------------------------------ functions
    def _build_functions(self) -> None:
        geometry = self.geometry
        q = ca.SX.sym("q", DOF)
        centres = geometry.sphere_centres(q)  # (S, 3)
        self._centres = ca.Function("centres", [q], [centres])
        flat = ca.vec(centres.T)  # (3S,): sphere s at 3s … 3s+2
        self._centres_jac = ca.Function("centres_jac", [q], [flat, ca.jacobian(flat, q)])
        position, rotation = geometry.ee_pose(q)
        goal = [position]
        if self.goal_axis is not None:
            goal.append(ca.dot(rotation[:, 2], ca.DM(self.goal_axis)))
        goal = ca.vertcat(*goal)
        self._goal = ca.Function("goal", [q], [goal])
        self._goal_jac = ca.Function("goal_jac", [q], [goal, ca.jacobian(goal, q)])
        c = ca.SX.sym("c", 3)
        self._numpy_rows = _NumpyRows.build(self, self._build_distances(c))
        self._build_second_derivatives(q, flat, goal, c)
        self._build_operators()

    def _build_distances(self, c: ca.SX) -> dict:
        """One distance function per obstacle, of a point ``c`` (radius 0; rows subtract
        theirs), and its gradient; the planes' ``(point, normal)`` by obstacle."""
        obstacles = self.geometry.obstacles
        kinds = self.problem.arm.model.geom_type[obstacles.geoms]
        self._distance, self._distance_grad = [], []
        plane = {}
        for o in range(len(obstacles)):
            if kinds[o] == mujoco.mjtGeom.mjGEOM_PLANE:
                normal = obstacles.rot[o][:, 2]
                point = obstacles.pos[o] + obstacles.half[o][2] * normal
                phi = sphere_plane(c, 0.0, point, normal)
            else:
                phi = sphere_rounded_box(
                    c,
                    0.0,
                    obstacles.pos[o],
                    obstacles.rot[o],
                    obstacles.half[o],
                    obstacles.rounding[o],
                )
            self._distance.append(ca.Function(f"phi{o}", [c], [phi]))
            if kinds[o] == mujoco.mjtGeom.mjGEOM_PLANE:
                # a plane as a "box" of no extent (rot = I, half = 0) is wrong; kept apart
                plane[o] = (point, normal)
            self._distance_grad.append(ca.Function(f"dphi{o}", [c], [phi, ca.gradient(phi, c)]))
        return plane

    def _build_second_derivatives(self, q: ca.SX, flat: ca.SX, goal: ca.SX, c: ca.SX) -> None:
        """Second derivatives, for solve_ipopt's Hessian of the Lagrangian (_IpoptRound)."""
        weights = ca.SX.sym("w", flat.shape[0])
        self._centres_hess = ca.Function(
            "centres_hess", [q, weights], [ca.hessian(ca.dot(weights, flat), q)[0]]
        )
        self._distance_hess = []
        for o, phi_o in enumerate(self._distance):
            phi = phi_o(c)
            hess, grad = ca.hessian(phi, c)
            self._distance_hess.append(ca.Function(f"hphi{o}", [c], [phi, grad, hess]))
        lam_goal = ca.SX.sym("lam", goal.shape[0])
        self._goal_hess = ca.Function(
            "goal_hess", [q, lam_goal], [ca.hessian(ca.dot(lam_goal, goal), q)[0]]
        )
        # τ_k of (q_{k−1}, q_k, q_{k+1}) by central differences, and μᵀ τ_k's Hessian (21, 21)
        q3, mu = ca.SX.sym("q3", 3 * DOF), ca.SX.sym("mu", DOF)
        before, here, after = q3[:DOF], q3[DOF : 2 * DOF], q3[2 * DOF :]
        tau = self.dynamics.inverse_dynamics(
            here, (after - before) / (2 * self.dt), (after - 2 * here + before) / self.dt**2
        )
        self._torque_hess_one = ca.Function(
            "torque_hess", [q3, mu], [ca.hessian(ca.dot(mu, tau), q3)[0]]
        )

    def _build_operators(self) -> None:
        """The mapped Functions over every knot or point, and the linear operators."""
        n = self.knots
        self._buffered: dict[tuple[str, int | None], _Buffered] = {}
        self._torques = self.dynamics.mapped("inverse_dynamics", n + 1)
        # the cost's finite-difference operator D (N·7, (N+1)·7): D x = vec(q_{k+1} − q_k)
        eye = sp.identity(DOF, format="csr")
        diff = sp.diags([-np.ones(n), np.ones(n)], [0, 1], shape=(n, n + 1), format="csr")
        self._diff = sp.kron(diff, eye, format="csc")
        # interpolation of the checked points: P = W Q, W (M, N+1)
        rows = np.concatenate([np.arange(self.points)] * 2)
        cols = np.concatenate([self.point_a, self.point_b])
        vals = np.concatenate([1.0 - self.point_s, self.point_s])
        self._interp = sp.csr_matrix((vals, (rows, cols)), shape=(self.points, n + 1))

    def _fast(self, name: str, function: ca.Function, count: int | None = None) -> _Buffered:
        """``function`` (mapped over ``count`` if given) as a :class:`_Buffered`, kept."""
        key = (name, count)
        if key not in self._buffered:
            self._buffered[key] = _Buffered(function if count is None else function.map(count))
        return self._buffered[key]

    # ------------------------------------------------------------ values
    def _check(self, Q) -> np.ndarray:
        return self.problem.check_positions(Q, "Q")

    def point_positions(self, Q) -> np.ndarray:
        """The checked points (M, 7): the knots, then the interior points of each segment."""
        return self._interp @ self._check(Q)

    def cost(self, Q) -> float:
        """``f(Q) = Σ_k ‖q_{k+1} − q_k‖²`` (rad²)."""
        Q = self._check(Q)
        return float(np.sum(np.diff(Q, axis=0) ** 2))

    def clearances(self, Q) -> np.ndarray:
        """Every clearance row (K) at every checked point (M): (M, K), metres."""
        return self.point_clearances(self.point_positions(Q))

    def point_clearances(self, points) -> np.ndarray:
        """Every clearance row (K) at each configuration of ``points`` (M, 7): (M, K), m.

        The sphere centres come from :class:`~labkit.geometry.symbolic.SymbolicArm` (one
        mapped call), the distances from :mod:`labkit.geometry.distance` in numpy, the
        same formulas as the symbolic rows (equal to 1e-12, tested). Why not the mapped
        symbolic rows: 12 ms for table_clutter's 101 points × 663 rows, against 4 ms
        (measured, CPU time).
        """
        points = np.asarray(points, dtype=float)
        (flat,) = self._fast("centres", self._centres, len(points))(points)  # (S, 3M)
        centres = flat.reshape(flat.shape[0], len(points), 3).transpose(1, 0, 2)
        return self._numpy_rows(centres)

    def _groups(self, Q) -> dict[str, np.ndarray]:
        """Each group's violations, elementwise (0 where met)."""
        problem = self.problem
        Q = self._check(Q)
        velocities = np.diff(Q, axis=0) / self.dt
        qd, qdd = finite_differences(Q, self.dt)
        torques = self._fast("torques", self._torques)(Q, qd, qdd)[0].T
        rates = np.diff(torques, axis=0) / self.dt
        goal = np.asarray(self._goal(Q[-1])).ravel()
        groups = {
            "start": np.abs(Q[0] - problem.start),
            "joint_limits": np.maximum(problem.lower - Q, 0) + np.maximum(Q - problem.upper, 0),
            "velocity": np.maximum(np.abs(velocities) - self.velocity_limits, 0),
            "torque": np.maximum(np.abs(torques) - self.torque_limits, 0),
            "torque_rate": np.maximum(np.abs(rates) - self.torque_rate_limits, 0),
            "goal_box": np.maximum(self.goal_lower - goal[:3], 0)
            + np.maximum(goal[:3] - self.goal_upper, 0),
            "approach": np.maximum(self.goal_cos - goal[3:], 0)
            if self.goal_cos is not None
            else np.zeros(0),
            "clearance": np.maximum(self.margin - self.clearances(Q), 0),
        }
        return groups

    def violation(self, Q) -> float:
        """The l1 sum of every constraint's violation at ``Q`` (mixed units, 0 when
        feasible): start (rad), joint limits (rad), interval velocities (rad/s), knot
        torques (N·m), torque rates (N·m/s), the goal box (m), the approach cone (cosine)
        and ``margin − clearance`` of every sphere–obstacle row at every checked point
        (m), each with the tightened limits (module docstring). Whatever a convex step
        kept, this counts every row."""
        return float(sum(v.sum() for v in self._groups(Q).values()))

    def violations(self, Q) -> Violations:
        """The worst violation of each group at ``Q`` (:class:`Violations`)."""
        return Violations(**{k: float(v.max(initial=0.0)) for k, v in self._groups(Q).items()})

    def merit(self, Q, penalty: float) -> float:
        """TrajOpt's l1 merit ``f(Q) + penalty · violation(Q)``."""
        penalty = positive(penalty, "penalty", "a weight")
        return self.cost(Q) + penalty * self.violation(Q)

    def convex_step(self, Q, radius: float, penalty: float) -> ConvexStep:
        """TrajOpt's convex subproblem at ``Q`` with trust region ``radius`` and l1
        ``penalty``, solved: :func:`labkit.trajopt.convex.convex_step` (the subproblem)."""
        return convex_step(self, Q, radius, penalty)

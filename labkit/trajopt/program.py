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

- :func:`solve_ipopt`: the programme as one ``nlpsol`` (IPOPT, exact Hessians) with only
  the clearance rows near the current guess and the torque rows near their limits, its
  constraints, Jacobian and Lagrangian
  Hessian assembled in numpy from small mapped SX Functions (``_IpoptRound``: CasADi's
  own Hessian of the whole graph cost 90 ms an evaluation in MX, 8.4 s to generate in
  SX; these 20–40 ms); after each solve every row at every checked point is evaluated
  and every segment certified
  (:meth:`~labkit.geometry.arm_model.ArmSphereModel.edge_free`), and the missing rows
  (or more points on the segments around an uncertified one) are added for the next
  round.
- the student's SCP (TrajOpt, Schulman et al. 2014): :meth:`TrajectoryProgram.convex_step`
  is TrajOpt's convex subproblem at ``Q`` (exact quadratic cost, every constraint
  linearised, its violation penalised in l1 with slack variables, a box trust region),
  one CasADi ``conic`` call; :meth:`~TrajectoryProgram.merit` is the l1 merit
  ``f(Q) + μ · violation(Q)`` its accept test compares. :class:`ScpResult` is what the
  loop returns so that the grader can recompute the merits.

Why rows near the guess only: table_clutter has 663 sphere–obstacle rows per point; at
the knots and one midpoint per segment that is 67k constraints, all but a few hundred
metres from active (and :func:`solve_ipopt` hands IPOPT one soft minimum per point and
obstacle of the rows it keeps). Rows further than ``near`` from ``margin`` are left out of a
subproblem; a step that violates one of them shows in the true merit, which the accept
test compares, and in IPOPT's next round.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import mujoco
import numpy as np
import scipy.sparse as sp

from labkit.geometry.symbolic import SymbolicArm
from labkit.geometry.symbolic_distance import sphere_plane, sphere_rounded_box
from labkit.returns import register_return_type
from labkit.trajopt.dynamics import SymbolicDynamics
from labkit.trajopt.problem import TrajectoryProblem, finite_differences
from labkit.validation import positive

__all__ = [
    "ConvexStep",
    "IpoptResult",
    "ScpResult",
    "TrajectoryProgram",
    "Violations",
    "solve_ipopt",
    "QP_SOLVERS",
]

_NDOF = 7
#: segments within this many of an uncertified one are refined too (solve_ipopt)
_REFINE_SPREAD = 5
#: conic solvers of CasADi that :meth:`TrajectoryProgram.convex_step` accepts
QP_SOLVERS = ("osqp", "highs", "qpoases", "proxqp", "daqp", "piqp")


@dataclass(frozen=True)
class ConvexStep:
    """TrajOpt's convex subproblem at ``Q``, solved (:meth:`TrajectoryProgram.convex_step`).

    - ``positions`` (N+1, 7): the minimiser ``Q'`` of the convex model;
    - ``predicted_merit``: the model's merit at ``Q'``: the exact cost ``f(Q')`` plus
      ``penalty`` times the linearised constraints' l1 violation there;
    - ``model_merit_at_start``: the model's merit at ``Q`` itself (``Q' = Q``), equal to
      ``merit(Q, penalty)`` when every violated row is in the model (it always is), so
      ``merit(Q) − predicted_merit`` is the predicted improvement (≥ 0);
    - ``radius``, ``penalty``: the trust region and the penalty it was solved with;
    - ``status``: the QP solver's return status; ``success``: whether it says solved;
    - ``rows``: constraint rows in the model (clearance, torque, ...), ``seconds``: the
      time to linearise, ``qp_seconds`` in the QP solver.
    """

    positions: np.ndarray
    predicted_merit: float
    model_merit_at_start: float
    radius: float
    penalty: float
    status: str
    success: bool
    rows: dict[str, int]
    seconds: float
    qp_seconds: float


@dataclass(frozen=True)
class ScpResult:
    """What an SCP loop returns: the final ``positions`` (N+1, 7) and ``accepted``, the
    ``(positions, penalty)`` of every accepted iterate starting with the initial guess
    (with the penalty the step to it was accepted under; the guess has the first
    penalty), so that the grader can recompute ``merit`` and check that no accepted step
    raised it: ``merit(accepted[i+1][0], accepted[i+1][1]) ≤ merit(accepted[i][0],
    accepted[i+1][1])``. ``qps`` counts the convex subproblems solved, ``seconds`` the
    time."""

    positions: np.ndarray
    accepted: list[tuple[np.ndarray, float]]
    qps: int = 0
    seconds: float = 0.0
    info: dict = field(default_factory=dict)


def _scp_to_plain(result: ScpResult) -> tuple:
    accepted = list(result.accepted)
    return (
        np.asarray(result.positions, dtype=float),
        [np.asarray(positions, dtype=float) for positions, _ in accepted],
        [float(penalty) for _, penalty in accepted],
        int(result.qps),
        float(result.seconds),
    )


def _scp_from_plain(positions, iterates, penalties, qps, seconds) -> ScpResult:
    if not isinstance(positions, np.ndarray) or not all(
        isinstance(q, np.ndarray) for q in iterates
    ):
        raise TypeError("an ScpResult holds arrays of knots: its positions and accepted iterates")
    if len(iterates) != len(penalties):
        raise ValueError("an ScpResult's accepted list pairs each iterate with its penalty")
    accepted = [(q, float(mu)) for q, mu in zip(iterates, penalties, strict=True)]
    return ScpResult(positions, accepted, int(qps), float(seconds))


register_return_type(ScpResult, "scp_result", _scp_to_plain, _scp_from_plain)


@dataclass(frozen=True)
class IpoptResult:
    """What :func:`solve_ipopt` returned: ``positions`` (N+1, 7), IPOPT's ``status`` of
    the last round, ``iterations`` (all rounds), ``build_seconds`` and ``solve_seconds``
    (all rounds), ``rounds``, ``clearance_rows`` of the last round, and ``certified``:
    whether every segment was certified free under the sphere model at the end."""

    positions: np.ndarray
    status: str
    iterations: int
    build_seconds: float
    solve_seconds: float
    rounds: int
    clearance_rows: int
    certified: bool
    history: list[dict] = field(default_factory=list)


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
    :data:`QP_SOLVERS`; ``penalise``: ``"violated"`` (default) gives slacks to the rows
    violated at ``Q`` only and keeps the linearisations of the others as constraints
    (``d = 0`` meets them, so the subproblem stays feasible), ``"all"`` gives every
    nonlinear row a slack (TrajOpt's plain l1 model). Measured on table_clutter's warm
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

        arm, n = problem.arm, problem.knots
        self.knots, self.dt = n, problem.dt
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

        # the checked points: knots, then the interior points segment by segment
        knots_idx = np.arange(n + 1)
        seg = np.repeat(np.arange(n), len(fractions))
        frac = np.tile(fractions, n)
        self.point_a = np.concatenate([knots_idx, seg])
        self.point_b = np.concatenate([knots_idx, seg + 1])
        self.point_s = np.concatenate([np.zeros(n + 1), frac])
        self.points = len(self.point_a)

        self.geometry = SymbolicArm.from_arm(arm)
        self.dynamics = SymbolicDynamics.from_arm(arm)
        self.sphere_model = self.geometry.model
        pairs = self.geometry.rows.obstacle_pairs
        self.row_sphere, self.row_obstacle = pairs[:, 0].copy(), pairs[:, 1].copy()
        self.row_radius = self.geometry.spheres.radius[self.row_sphere]
        self.obstacle_count = int(self.row_obstacle.max()) + 1 if len(pairs) else 0
        self._build_functions()

    # ------------------------------------------------------------ functions
    def _build_functions(self) -> None:
        geometry, n = self.geometry, self.knots
        q = ca.SX.sym("q", _NDOF)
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
        # one distance function per obstacle, of a point (radius 0; rows subtract theirs)
        obstacles = geometry.obstacles
        kinds = self.problem.arm.model.geom_type[obstacles.geoms]
        c = ca.SX.sym("c", 3)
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
        self._numpy_rows = _NumpyRows.build(self, plane)
        # second derivatives, for solve_ipopt's Hessian of the Lagrangian (_IpoptRound)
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
        q3, mu = ca.SX.sym("q3", 3 * _NDOF), ca.SX.sym("mu", _NDOF)
        before, here, after = q3[:_NDOF], q3[_NDOF : 2 * _NDOF], q3[2 * _NDOF :]
        tau = self.dynamics.inverse_dynamics(
            here, (after - before) / (2 * self.dt), (after - 2 * here + before) / self.dt**2
        )
        self._torque_hess_one = ca.Function(
            "torque_hess", [q3, mu], [ca.hessian(ca.dot(mu, tau), q3)[0]]
        )
        self._torque_hess = self._torque_hess_one.map(n + 1)
        self._clearance_all = geometry.mapped("clearance", self.points)
        self._buffered: dict[tuple[str, int | None], _Buffered] = {}
        self._torque_jac = self.dynamics.mapped("jacobian", n + 1)
        self._torques = self.dynamics.mapped("inverse_dynamics", n + 1)
        # the cost's finite-difference operator D (N·7, (N+1)·7): D x = vec(q_{k+1} − q_k)
        eye = sp.identity(_NDOF, format="csr")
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

    # ------------------------------------------------------------ linearisation
    def _clearance_rows(self, Q, points, rows_mask=None):
        """Values (R,) and Jacobians (R, (N+1)·7) sparse of the clearance rows (point i,
        row r) where ``rows_mask`` (M, K) is True (default: within ``margin + near``)."""
        C = self.clearances(Q)
        mask = C < self.margin + self.near if rows_mask is None else rows_mask
        pi, ri = np.nonzero(mask)
        values = C[pi, ri]
        if not len(pi):
            return values, sp.csr_matrix((0, (self.knots + 1) * _NDOF)), (pi, ri)
        used = np.unique(pi)
        flat, jac = self._fast("centres_jac", self._centres_jac, len(used))(points[used])
        flat = np.asarray(flat)  # (3S, U)
        jac = np.asarray(jac).reshape(-1, len(used), _NDOF)  # (3S, U, 7)
        where = np.searchsorted(used, pi)
        spheres = self.row_sphere[ri]
        obstacles = self.row_obstacle[ri]
        grads = np.zeros((len(pi), 3))
        for o in np.unique(obstacles):
            sel = np.flatnonzero(obstacles == o)
            centre = np.stack([flat[3 * spheres[sel] + c, where[sel]] for c in range(3)])
            _, g = self._fast(f"dphi{o}", self._distance_grad[o], len(sel))(centre.T)
            grads[sel] = np.asarray(g).T
        # d c_s / d q at the point: (R, 3, 7)
        jc = np.stack([jac[3 * spheres + c, where] for c in range(3)], axis=1)
        row_jac = np.einsum("rc,rcj->rj", grads, jc)  # (R, 7)
        a, b, s = self.point_a[pi], self.point_b[pi], self.point_s[pi]
        data = np.concatenate([(1 - s)[:, None] * row_jac, s[:, None] * row_jac], axis=1)
        cols = np.concatenate(
            [a[:, None] * _NDOF + np.arange(_NDOF), b[:, None] * _NDOF + np.arange(_NDOF)], axis=1
        )
        rows = np.repeat(np.arange(len(pi)), 2 * _NDOF)
        J = sp.csr_matrix(
            (data.ravel(), (rows, cols.ravel())), shape=(len(pi), (self.knots + 1) * _NDOF)
        )
        return values, J, (pi, ri)

    def _torque_linearisation(self, Q, knots=None):
        """Knot torques (N+1, 7) and their Jacobian ((N+1)·7, (N+1)·7) sparse, its rows
        those of ``knots`` only (default: every knot; the others' rows are zero)."""
        n, dt = self.knots, self.dt
        qd, qdd = finite_differences(Q, dt)
        tau = self._fast("torques", self._torques)(Q, qd, qdd)[0].T
        k = np.arange(n + 1) if knots is None else np.unique(knots).astype(int)
        if not len(k):
            return tau, sp.csr_matrix(((n + 1) * _NDOF, (n + 1) * _NDOF))
        dq, dqd, dqdd = (
            np.asarray(m).reshape(_NDOF, len(k), _NDOF).transpose(1, 0, 2)
            for m in self._fast("torque_jac", self.dynamics.jacobian, len(k))(Q[k], qd[k], qdd[k])
        )  # (K, 7, 7) each
        # τ_k depends on q_{k−1}, q_k, q_{k+1} (padded: q_{−1} = q_0, q_{N+1} = q_N)
        prev = -dqd / (2 * dt) + dqdd / dt**2
        here = dq - 2 * dqdd / dt**2
        nxt = dqd / (2 * dt) + dqdd / dt**2
        blocks = []
        for offset, block in ((-1, prev), (0, here), (1, nxt)):
            col = np.clip(k + offset, 0, n)
            blocks.append((k, col, block))
        rows, cols, data = [], [], []
        r_idx = np.arange(_NDOF)
        for kk, col, block in blocks:
            rr = (kk[:, None, None] * _NDOF + r_idx[None, :, None]) + 0 * r_idx[None, None, :]
            cc = (col[:, None, None] * _NDOF + r_idx[None, None, :]) + 0 * r_idx[None, :, None]
            rows.append(rr.ravel())
            cols.append(cc.ravel())
            data.append(block.ravel())
        size = (n + 1) * _NDOF
        J = sp.csr_matrix(
            (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(size, size)
        )
        return tau, J

    def convex_step(self, Q, radius: float, penalty: float) -> ConvexStep:
        """TrajOpt's convex subproblem at ``Q``, solved by one CasADi ``conic`` call.

        With ``d = Q' − Q`` (flattened knot by knot) and slacks ``t ≥ 0``:

            minimise   f(Q + d) + penalty · Σ t
            subject to l_i − t_i ≤ g_i(Q) + J_i d ≤ u_i + t_i     for every row i in the model
                       lower ≤ q_k + d_k ≤ upper,  |d|_∞ ≤ radius,  q_0 + d_0 = start

        ``f`` exactly (a quadratic), ``g_i`` linearised: the velocities (linear, all
        rows), the knot torques and torque rates (``SymbolicDynamics``' Jacobians, the
        rows above ``keep`` times their limit), the goal (``SymbolicArm.ee_pose``'s
        Jacobian) and the clearance rows within ``margin + near`` at the checked points
        (the sphere centres' Jacobians of ``SymbolicArm`` times each obstacle's distance
        gradient). At its minimum ``t_i`` is row i's linearised l1 violation, so the
        minimum is the model's merit (:attr:`ConvexStep.predicted_merit`).
        """
        started = time.perf_counter()
        radius = positive(radius, "radius", "rad")
        penalty = positive(penalty, "penalty", "a weight")
        problem, n, dt = self.problem, self.knots, self.dt
        Q = self._check(Q)
        x = Q.ravel()
        size = x.size
        points = self._interp @ Q

        blocks = []  # (J, g, lower, upper) with lower/upper on g + J d
        counts = {}
        # velocities: (q_{k+1} − q_k) / dt, exact
        D = self._diff / dt
        v = D @ x
        vmax = np.tile(self.velocity_limits, n)
        blocks.append((D, v, -vmax, vmax))
        counts["velocity"] = len(v)
        # the torques' Jacobian only at the knots of the rows kept (table_clutter's warm
        # start keeps none: 8 ms a step less, measured)
        tau_f = self._fast("torques", self._torques)(Q, *finite_differences(Q, dt))[0].T.ravel()
        tmax = np.tile(self.torque_limits, n + 1)
        keep_t = np.flatnonzero(np.abs(tau_f) >= self.keep * tmax)
        rate = (self._diff @ tau_f) / dt
        rmax = np.tile(self.torque_rate_limits, n)
        keep_r = np.flatnonzero(np.abs(rate) >= self.keep * rmax)
        needed = np.concatenate([keep_t // _NDOF, keep_r // _NDOF, keep_r // _NDOF + 1])
        _, Jt = self._torque_linearisation(Q, needed)
        blocks.append((Jt[keep_t], tau_f[keep_t], -tmax[keep_t], tmax[keep_t]))
        counts["torque"] = len(keep_t)
        Jr = (self._diff @ Jt) / dt
        blocks.append((Jr[keep_r], rate[keep_r], -rmax[keep_r], rmax[keep_r]))
        counts["torque_rate"] = len(keep_r)
        goal, Jg = (np.asarray(m) for m in self._goal_jac(Q[-1]))
        goal = goal.ravel()
        Jg_full = sp.csr_matrix(
            (
                Jg.ravel(),
                (
                    np.repeat(np.arange(len(goal)), _NDOF),
                    np.tile(n * _NDOF + np.arange(_NDOF), len(goal)),
                ),
            ),
            shape=(len(goal), size),
        )
        glo = np.concatenate(
            [self.goal_lower, [self.goal_cos] if self.goal_cos is not None else []]
        )
        ghi = np.concatenate([self.goal_upper, [np.inf] * (len(goal) - 3)])
        blocks.append((Jg_full, goal, glo, ghi))
        counts["goal"] = len(goal)
        cv, Jc, _ = self._clearance_rows(Q, points)
        blocks.append((Jc, cv, np.full(len(cv), self.margin), np.full(len(cv), np.inf)))
        counts["clearance"] = len(cv)

        J = sp.vstack([b[0] for b in blocks], format="csr")
        g = np.concatenate([b[1] for b in blocks])
        lo = np.concatenate([b[2] for b in blocks])
        hi = np.concatenate([b[3] for b in blocks])
        # Linear rows met at Q stay hard (TrajOpt keeps convex constraints as constraints;
        # d = 0 meets them, so the subproblem is feasible); every other row gets a slack.
        linear = np.zeros(len(g), dtype=bool)
        linear[: counts["velocity"]] = True
        hard = (linear | (self.penalise == "violated")) & (g >= lo) & (g <= hi)
        soft = np.flatnonzero(~hard)
        hard = np.flatnonzero(hard)
        m = len(soft)
        slack = sp.identity(m, format="csr")
        Js = J[soft]
        upper_rows = np.flatnonzero(np.isfinite(hi[soft]))
        lower_rows = np.flatnonzero(np.isfinite(lo[soft]))
        A = sp.vstack(
            [
                sp.hstack([J[hard], sp.csr_matrix((len(hard), m))]),
                sp.hstack([Js[upper_rows], -slack[upper_rows]]),
                sp.hstack([Js[lower_rows], slack[lower_rows]]),
            ],
            format="csc",
        )
        gs, los, his = g[soft], lo[soft], hi[soft]
        lba = np.concatenate(
            [(lo - g)[hard], np.full(len(upper_rows), -np.inf), (los - gs)[lower_rows]]
        )
        uba = np.concatenate(
            [(hi - g)[hard], (his - gs)[upper_rows], np.full(len(lower_rows), np.inf)]
        )
        # cost: ‖D0 (x + d)‖² + penalty Σ t  →  ½ dᵀ H d + hᵀ d
        D0 = self._diff
        H = 2 * (D0.T @ D0)
        H = sp.block_diag([H, sp.csr_matrix((m, m))], format="csc")
        h = np.concatenate([2 * (D0.T @ (D0 @ x)), np.full(m, penalty)])
        lower = np.tile(problem.lower, n + 1) - x
        upper = np.tile(problem.upper, n + 1) - x
        lbx = np.clip(lower, -radius, radius)
        ubx = np.clip(upper, -radius, radius)
        lbx[:_NDOF] = ubx[:_NDOF] = problem.start - x[:_NDOF]
        lbx = np.concatenate([lbx, np.zeros(m)])
        ubx = np.concatenate([ubx, np.full(m, np.inf)])
        setup = time.perf_counter() - started

        qp_started = time.perf_counter()
        solution, status, success = _solve_qp(self.qp_solver, H, h, A, lba, uba, lbx, ubx)
        qp_seconds = time.perf_counter() - qp_started
        d = solution[:size]
        # the model's violation at d, recomputed from the rows (not the solver's slacks)
        lin = g + J @ d
        model_violation = np.sum(np.maximum(lo - lin, 0) + np.maximum(lin - hi, 0))
        new = (x + d).reshape(Q.shape)
        start_violation = np.maximum(lo - g, 0) + np.maximum(g - hi, 0)
        limits0 = np.sum(np.maximum(problem.lower - Q, 0) + np.maximum(Q - problem.upper, 0))
        limits1 = np.sum(np.maximum(problem.lower - new, 0) + np.maximum(new - problem.upper, 0))
        start0 = np.abs(Q[0] - problem.start).sum()
        predicted = self.cost(new) + penalty * (model_violation + limits1)
        at_start = self.cost(Q) + penalty * (start_violation.sum() + limits0 + start0)
        return ConvexStep(
            positions=new,
            predicted_merit=float(predicted),
            model_merit_at_start=float(at_start),
            radius=radius,
            penalty=penalty,
            status=status,
            success=success,
            rows=counts,
            seconds=setup,
            qp_seconds=qp_seconds,
        )


def _to_casadi(matrix: sp.spmatrix) -> ca.DM:
    csc = sp.csc_matrix(matrix)
    csc.sort_indices()
    sparsity = ca.Sparsity(
        csc.shape[0], csc.shape[1], csc.indptr.astype(np.int64).tolist(), csc.indices.tolist()
    )
    return ca.DM(sparsity, csc.data)


_QP_OPTIONS = {
    "osqp": {
        "osqp": {
            "verbose": False,
            "eps_abs": 1e-5,
            "eps_rel": 1e-5,
            "max_iter": 20000,
            "polish": True,
        },
        "error_on_fail": False,
    },
    # HiGHS's active-set QP ran past a minute on one subproblem of the reversed narrow passage
    # (the first 6 took 0.2–0.5 s each, measured): an iteration cap ends it, the step
    # is then judged by its true merit like any other
    "highs": {
        "highs": {"output_flag": False, "qp_iteration_limit": 20000},
        "error_on_fail": False,
    },
    "qpoases": {"printLevel": "none", "error_on_fail": False, "sparse": True},
    "proxqp": {"error_on_fail": False, "proxqp": {"eps_abs": 1e-7}},
    "daqp": {"error_on_fail": False},
    # PIQP (proximal interior point, sparse): 6 ms on table_clutter's first subproblem
    # (819 rows, 453 variables) where HiGHS took 117 and OSQP 88, to the same minimum
    "piqp": {"error_on_fail": False},
}


def _solve_qp(solver, H, h, A, lba, uba, lbx, ubx):
    """Minimise ``½ zᵀ H z + hᵀ z`` subject to ``lba ≤ A z ≤ uba``, ``lbx ≤ z ≤ ubx`` with
    CasADi's conic ``solver``; the minimiser, the status and whether it succeeded."""
    Hc, Ac = _to_casadi(sp.triu(H) + sp.triu(H, 1).T), _to_casadi(A)
    qp = ca.conic("step", solver, {"h": Hc.sparsity(), "a": Ac.sparsity()}, _QP_OPTIONS[solver])
    out = qp(h=Hc, g=h, a=Ac, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
    stats = qp.stats()
    return (
        np.asarray(out["x"]).ravel(),
        str(stats.get("return_status", "")),
        bool(stats.get("success", False)),
    )


# ------------------------------------------------------------------ IPOPT
class _Buffered:
    """A CasADi Function evaluated on numpy arrays through ``Function.buffer`` (no DM):
    ``call(*arrays)`` returns each output as a numpy matrix of its shape. Inputs are
    given as the transposes of the Function's (rows of a (T, 7) array are the columns
    of a (7, T) input: the same memory, column-major). Why: converting the outputs of a
    DM call to numpy went element by element through Python, 0.24 of 0.54 s of the
    Jacobian and Hessian evaluations (table_clutter, measured)."""

    def __init__(self, function: ca.Function):
        if not all(function.sparsity_out(i).is_dense() for i in range(function.n_out())):
            args = [ca.MX.sym(f"x{i}", function.sparsity_in(i)) for i in range(function.n_in())]
            dense = [ca.densify(out) for out in function.call(args)]
            function = ca.Function(function.name(), args, dense)
        self.function = function
        self.shapes = [function.size_out(i) for i in range(function.n_out())]
        self._buffer, self._evaluate = function.buffer()

    def __call__(self, *arrays) -> list[np.ndarray]:
        keep = [np.ascontiguousarray(a, dtype=float) for a in arrays]
        for i, a in enumerate(keep):
            self._buffer.set_arg(i, memoryview(a))
        outputs = [np.empty(r * c) for r, c in self.shapes]
        for i, out in enumerate(outputs):
            self._buffer.set_res(i, memoryview(out))
        self._evaluate()
        return [out.reshape((c, r)).T for out, (r, c) in zip(outputs, self.shapes, strict=True)]


def _pattern(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]):
    """The CasADi sparsity of the entries (rows, cols) (duplicates summed) and, for each
    entry, its nonzero's index in that sparsity (column-major, as CasADi stores them)."""
    key = cols.astype(np.int64) * shape[0] + rows
    unique, where = np.unique(key, return_inverse=True)
    colind = np.searchsorted(unique // shape[0], np.arange(shape[1] + 1))
    sparsity = ca.Sparsity(
        shape[0], shape[1], colind.astype(np.int64).tolist(), (unique % shape[0]).tolist()
    )
    return sparsity, where, len(unique)


@dataclass(frozen=True)
class _Derivatives:
    """The clearance rows' derivatives at one iterate (:meth:`_IpoptRound._clearance`):
    the sphere rows' ``values`` (R,), each row's centre Jacobian ``centre_jacobians``
    (R, 3, 7), the distance ``gradients`` (R, 3) and
    ``hessians`` (R, 3, 3) in the centre, ``row`` ``∇_q c_r`` (R, 7), each row's
    ``weights`` in its group's soft minimum (R,; ones without one) and ``group_row``, the
    constraint rows' ``∇_q h_g`` (G, 7)."""

    values: np.ndarray
    centre_jacobians: np.ndarray
    gradients: np.ndarray
    hessians: np.ndarray
    row: np.ndarray
    weights: np.ndarray
    group_row: np.ndarray


class _IpoptRound:
    """One round of :func:`solve_ipopt`: the constraints ``g(x)``, their Jacobian and the
    Lagrangian's Hessian as numpy evaluations with fixed sparsity, ``x = vec(Q)`` knot by
    knot.

    Why by hand: CasADi's own Hessian of the whole programme colours the (N+1)·7 variables
    (every torque couples three knots: ~35 colours) and sweeps the whole graph once per
    colour: 90 ms an evaluation through MX, 8.4 s to generate in SX (table_clutter, 3101
    rows, measured). The Lagrangian is a sum of small terms, so its Hessian is a sum of
    small dense blocks, each one small Function mapped: ``μ_kᵀ τ_k(q_{k−1}, q_k, q_{k+1})``
    (21 × 21, with ``μ_k = λ_τ,k + (λ_ṫ,k−1 − λ_ṫ,k) / dt``: the torque rates are linear in
    the torques), the goal's (7 × 7) and, at each checked point ``q_p``, the clearance rows'

        ∇²_q Σ_r λ_r φ_o(x_s(q)) = Σ_s J_sᵀ (Σ_o λ_so ∇²φ_o) J_s + ∇²_q (Σ_s g_sᵀ x_s(q)),
        g_s = Σ_o λ_so ∇φ_o(x_s)

    (sphere centres ``x_s``, their Jacobians ``J_s``), scattered with the interpolation
    weights ``(1 − s)², s(1 − s), s²`` onto the knots ``a, b`` of the point.

    With ``soft = β`` (1/m) the rows of one point and one obstacle are one row, their
    soft minimum ``h = −(1/β) log Σ_r exp(−β c_r)``: ``min_r c_r − log(n)/β ≤ h ≤ min_r c_r``,
    so ``h ≥ margin`` keeps every sphere of the group at the margin, at most ``log(n)/β``
    more carefully than needed. With the weights ``w_r = exp(−β (c_r − h))`` (Σ w_r = 1)

        ∇h = Σ_r w_r ∇c_r,    ∇²h = Σ_r w_r ∇²c_r − β (Σ_r w_r ∇c_r ∇c_rᵀ − ∇h ∇hᵀ),

    so the Hessian above takes the multipliers ``λ_g w_r`` and a 7 × 7 term per point. Why:
    IPOPT's linear algebra grows with the rows (table_clutter: 3101 sphere rows at 6 ms an
    iteration in MUMPS against 1 ms for its 196 groups), and the rows of one obstacle at one point are mostly
    spheres of the same link at nearly the same distance (measured below, in
    :data:`SOFT_MINIMUM`).
    """

    def __init__(
        self,
        program: TrajectoryProgram,
        a,
        b,
        s,
        pi,
        ri,
        torque_knots=None,
        rate_knots=None,
        soft: float | None = None,
    ):
        self.program = program
        n = program.knots
        self.n, self.nx = n, _NDOF * (n + 1)
        # the knots with torque rows, the intervals k (τ_{k+1} − τ_k) with rate rows, and
        # the knots whose torques they need (default: every row)
        every = np.arange(n + 1)
        self.torque_knots = every if torque_knots is None else np.unique(torque_knots)
        self.rate_knots = every[:-1] if rate_knots is None else np.unique(rate_knots)
        self.evaluated = np.union1d(
            self.torque_knots, np.union1d(self.rate_knots, self.rate_knots + 1)
        ).astype(int)
        E = self.evaluated
        self._pos_t = np.searchsorted(E, self.torque_knots)
        self._pos_up = np.searchsorted(E, self.rate_knots + 1)
        self._pos_down = np.searchsorted(E, self.rate_knots)
        used = np.unique(pi)
        self.U, self.R = len(used), len(pi)
        self.pa, self.pb, self.ps = a[used], b[used], s[used]
        self.where = np.searchsorted(used, pi)
        self.spheres = program.row_sphere[ri]
        self.radius = program.row_radius[ri]
        obstacles = program.row_obstacle[ri]
        # the constraint rows: one per sphere row, or one per (point, obstacle) group;
        # (group_point, group_column) say where each row's multiplier goes between rounds
        self.soft = None if soft is None else positive(soft, "soft", "1/m")
        if self.soft is None:
            self.group = np.arange(self.R)
            self.group_point, self.group_column = np.asarray(pi), np.asarray(ri)
        else:
            keys, self.group = np.unique(
                np.asarray(pi) * program.obstacle_count + obstacles, return_inverse=True
            )
            self.group_point, self.group_column = np.divmod(keys, program.obstacle_count)
        self.G = int(self.group.max()) + 1 if self.R else 0
        self._group_sum = sp.csr_matrix(
            (np.ones(self.R), (self.group, np.arange(self.R))), shape=(self.G, self.R)
        )
        self.group_where = np.zeros(self.G, dtype=int)  # each group's point, in 0 … U−1
        self.group_where[self.group] = self.where
        # mapped over this round's counts (a Map is a new Function: ~1 ms to make,
        # measured), kept on the programme for the next round of the same size
        fast = program._fast
        self.by_obstacle = []
        for o in np.unique(obstacles):
            sel = np.flatnonzero(obstacles == o)
            value = fast(f"phi{o}", program._distance[o], len(sel))
            hess = fast(f"hphi{o}", program._distance_hess[o], len(sel))
            self.by_obstacle.append((sel, value, hess))
        self._centres_map = fast("centres", program._centres, self.U)
        self._centres_jac_map = fast("centres_jac", program._centres_jac, self.U)
        self._centres_hess_map = fast("centres_hess", program._centres_hess, self.U)
        m = len(self.evaluated)
        if m:
            self._torques = program._fast("torques", program.dynamics.inverse_dynamics, m)
            self._torque_jac = program._fast("torque_jac", program.dynamics.jacobian, m)
            self._torque_hess = program._fast("torque_hess", program._torque_hess_one, m)
        self._goal, self._goal_jac = _Buffered(program._goal), _Buffered(program._goal_jac)
        self._goal_hess = _Buffered(program._goal_hess)
        S3 = 3 * len(program.geometry.spheres)
        # sums over the rows of each point, and of each (sphere coordinate, point)
        self._per_point = sp.csr_matrix(
            (np.ones(self.R), (self.where, np.arange(self.R))), shape=(self.U, self.R)
        )
        self._group_per_point = sp.csr_matrix(
            (np.ones(self.G), (self.group_where, np.arange(self.G))), shape=(self.U, self.G)
        )
        self._per_centre = (
            (3 * self.spheres[:, None] + np.arange(3)) * self.U + self.where[:, None]
        ).ravel()
        self._centre_size = S3 * self.U
        self.goal_rows = 3 + (program.goal_cos is not None)
        sizes = [
            _NDOF * n,
            _NDOF * len(self.torque_knots),
            _NDOF * len(self.rate_knots),
            self.goal_rows,
            self.G,
        ]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.ng = int(self.offsets[-1])
        self._cached = None
        self._jacobian_pattern()
        self._hessian_pattern()

    # ------------------------------------------------------------ bounds
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        p, n = self.program, self.n
        vmax = np.tile(p.velocity_limits, n)
        tmax = np.tile(p.torque_limits, len(self.torque_knots))
        rmax = np.tile(p.torque_rate_limits, len(self.rate_knots))
        glo = np.concatenate([p.goal_lower, [p.goal_cos] if p.goal_cos is not None else []])
        ghi = np.concatenate([p.goal_upper, [np.inf] if p.goal_cos is not None else []])
        lbg = np.concatenate([-vmax, -tmax, -rmax, glo, np.full(self.G, p.margin)])
        ubg = np.concatenate([vmax, tmax, rmax, ghi, np.full(self.G, np.inf)])
        return lbg, ubg

    # ------------------------------------------------------------ patterns
    def _jacobian_pattern(self) -> None:
        n, dt, off = self.n, self.program.dt, self.offsets
        j = np.arange(_NDOF)
        k = np.arange(n)
        # velocities: (q_{k+1} − q_k) / dt, constant
        vr = np.tile(_NDOF * k[:, None] + j, 2).ravel()
        vc = np.concatenate([_NDOF * k[:, None] + j, _NDOF * (k + 1)[:, None] + j], 1).ravel()
        self._v_data = np.tile(np.concatenate([-np.ones(_NDOF), np.ones(_NDOF)]) / dt, n)
        # torques: blocks (offset o, evaluated knot e, row i, column j) of ∂τ_e/∂q onto
        # knot clip(e + o); a torque row takes its knot's blocks, a rate row
        # (τ_{k+1} − τ_k) / dt those of knot k+1 and, negated, of knot k
        E, m = self.evaluated, len(self.evaluated)
        shape = (3, m, _NDOF, _NDOF)
        entry = np.arange(int(np.prod(shape))).reshape(shape)
        col = np.broadcast_to(
            np.clip(E[None, :] + np.array([-1, 0, 1])[:, None], 0, n)[:, :, None, None] * _NDOF + j,
            shape,
        )

        def rows_of(count):
            return np.broadcast_to(
                np.arange(count)[None, :, None, None] * _NDOF + j[None, None, :, None],
                (3, count, _NDOF, _NDOF),
            ).ravel()

        self._torque_entries = entry[:, self._pos_t].ravel()
        tr, tc = rows_of(len(self._pos_t)), col[:, self._pos_t].ravel()
        self._rate_entries = np.concatenate(
            [entry[:, self._pos_up].ravel(), entry[:, self._pos_down].ravel()]
        )
        half = len(self._rate_entries) // 2
        self._rate_sign = np.concatenate([np.ones(half), -np.ones(half)]) / dt
        rr = np.tile(rows_of(len(self._pos_up)), 2)
        rc = np.concatenate([col[:, self._pos_up].ravel(), col[:, self._pos_down].ravel()])
        # goal rows: the last knot
        gr = np.repeat(np.arange(self.goal_rows), _NDOF)
        gc = np.tile(_NDOF * n + j, self.goal_rows)
        # clearance rows: (1 − s) at knot a, s at knot b of the row's point
        cr = np.repeat(np.arange(self.G), 2 * _NDOF)
        a, b = self.pa[self.group_where], self.pb[self.group_where]
        cc = np.concatenate([_NDOF * a[:, None] + j, _NDOF * b[:, None] + j], 1).ravel()
        rows = np.concatenate([vr, off[1] + tr, off[2] + rr, off[3] + gr, off[4] + cr])
        cols = np.concatenate([vc, tc, rc, gc, cc])
        self.jac_sparsity, self._jac_where, self._jac_nnz = _pattern(rows, cols, (self.ng, self.nx))

    def _hessian_pattern(self) -> None:
        n = self.n
        j = np.arange(_NDOF)
        entries = []  # (rows, cols) of each group's full blocks
        # the cost 2 DᵀD: diagonal blocks (k, k) and off-diagonal (k, k ± 1), diagonal only
        k = np.arange(n)
        lo, hi = (_NDOF * k[:, None] + j).ravel(), (_NDOF * (k + 1)[:, None] + j).ravel()
        entries.append((np.concatenate([lo, hi, lo, hi]), np.concatenate([lo, hi, hi, lo])))
        self._cost_data = np.concatenate([np.full(2 * len(lo), 2.0), np.full(2 * len(lo), -2.0)])
        # torques: the 21 local variables of evaluated knot e onto clip(e − 1), e, clip(e + 1)
        E, m = self.evaluated, len(self.evaluated)
        local = (np.clip(E[:, None] + np.array([-1, 0, 1]), 0, n)[:, :, None] * _NDOF + j).reshape(
            m, 3 * _NDOF
        )
        entries.append(
            (
                np.broadcast_to(local[:, :, None], (m, 21, 21)).ravel(),
                np.broadcast_to(local[:, None, :], (m, 21, 21)).ravel(),
            )
        )
        # goal: the last knot
        g = _NDOF * n + j
        entries.append((np.repeat(g, _NDOF), np.tile(g, _NDOF)))
        # clearance points: blocks (a, a), (a, b), (b, a), (b, b)
        a, b = self.pa, self.pb
        ends = np.stack([a, a, b, b]), np.stack([a, b, a, b])  # (4, U)
        r = ends[0][:, :, None, None] * _NDOF + j[None, None, :, None]
        c = ends[1][:, :, None, None] * _NDOF + j[None, None, None, :]
        shape = (4, self.U, _NDOF, _NDOF)
        entries.append((np.broadcast_to(r, shape).ravel(), np.broadcast_to(c, shape).ravel()))
        s = self.ps
        self._point_weights = np.stack([(1 - s) ** 2, (1 - s) * s, s * (1 - s), s**2])
        rows = np.concatenate([e[0] for e in entries])
        cols = np.concatenate([e[1] for e in entries])
        self._hess_keep = np.flatnonzero(rows <= cols)  # the upper triangle
        self.hess_sparsity, self._hess_where, self._hess_nnz = _pattern(
            rows[self._hess_keep], cols[self._hess_keep], (self.nx, self.nx)
        )

    # ------------------------------------------------------------ evaluations
    def _points(self, Q) -> np.ndarray:
        s = self.ps[:, None]
        return Q[self.pa] * (1 - s) + Q[self.pb] * s

    def _soft_minimum(self, values):
        """Each group's soft minimum (G,) and each row's weight in it (R,)."""
        beta = self.soft
        low = np.full(self.G, np.inf)
        np.minimum.at(low, self.group, values)
        e = np.exp(-beta * (values - low[self.group]))
        total = self._group_sum @ e
        return low - np.log(total) / beta, e / total[self.group]

    def _clearance(self, Q, order: int):
        """The sphere rows' values (R,); with ``order`` ≥ 1 the :class:`_Derivatives`."""
        if order:
            # IPOPT asks for the Jacobian, then the Hessian at the same iterate: one
            # evaluation of the distances' derivatives serves both
            key = Q.tobytes()
            if self._cached is None or self._cached[0] != key:
                self._cached = (key, self._clearance_derivatives(Q))
            return self._cached[1]
        P = self._points(Q)
        (centres,) = self._centres_map(P)  # (S, 3U)
        S = centres.shape[0]
        flat = centres.reshape(S, self.U, 3).transpose(0, 2, 1).reshape(3 * S, self.U)
        values = np.empty(self.R)
        for sel, value_map, _ in self.by_obstacle:
            sph = self.spheres[sel]
            centre = np.stack([flat[3 * sph + c, self.where[sel]] for c in range(3)])
            values[sel] = value_map(centre.T)[0].ravel()
        return values - self.radius

    def _clearance_derivatives(self, Q):
        P = self._points(Q)
        flat, jac = self._centres_jac_map(P)  # (3S, U): sphere s at rows 3s … 3s+2
        values = np.empty(self.R)
        grads = np.empty((self.R, 3))
        hessians = np.empty((self.R, 3, 3))
        for sel, _, hess_map in self.by_obstacle:
            sph = self.spheres[sel]
            centre = np.stack([flat[3 * sph + c, self.where[sel]] for c in range(3)])
            phi, grad, hess = hess_map(centre.T)
            values[sel] = phi.ravel()
            grads[sel] = grad.T
            hessians[sel] = hess.reshape(3, len(sel), 3).transpose(1, 0, 2)
        values -= self.radius
        jac = np.asarray(jac).reshape(-1, self.U, _NDOF)
        jc = np.stack([jac[3 * self.spheres + c, self.where] for c in range(3)], axis=1)
        row = np.einsum("rc,rcj->rj", grads, jc)  # (R, 7): ∇_q c_r at the row's point
        if self.soft is None:
            return _Derivatives(values, jc, grads, hessians, row, np.ones(self.R), row)
        _, weights = self._soft_minimum(values)
        group_row = self._group_sum @ (weights[:, None] * row)
        return _Derivatives(values, jc, grads, hessians, row, weights, group_row)

    def _group_values(self, values):
        return values if self.soft is None else self._soft_minimum(values)[0]

    def _knot_inputs(self, Q):
        """``q, q̇, q̈`` (central differences) at the evaluated knots, (m, 7) each."""
        qd, qdd = finite_differences(Q, self.program.dt)
        E = self.evaluated
        return Q[E], qd[E], qdd[E]

    def constraints(self, x) -> np.ndarray:
        n, dt = self.n, self.program.dt
        Q = np.asarray(x, dtype=float).reshape(n + 1, _NDOF)
        if len(self.evaluated):
            tau = self._torques(*self._knot_inputs(Q))[0].T  # (m, 7)
        else:
            tau = np.zeros((0, _NDOF))
        values = self._group_values(self._clearance(Q, 0))
        return np.concatenate(
            [
                (np.diff(Q, axis=0) / dt).ravel(),
                tau[self._pos_t].ravel(),
                ((tau[self._pos_up] - tau[self._pos_down]) / dt).ravel(),
                self._goal(Q[-1])[0].ravel(),
                values,
            ]
        )

    def jacobian(self, x) -> np.ndarray:
        """The nonzeros of ``∂g/∂x`` in :attr:`jac_sparsity`'s order."""
        n, dt = self.n, self.program.dt
        Q = np.asarray(x, dtype=float).reshape(n + 1, _NDOF)
        m = len(self.evaluated)
        if m:
            dq, dqd, dqdd = (
                d.reshape(_NDOF, m, _NDOF).transpose(1, 0, 2)
                for d in self._torque_jac(*self._knot_inputs(Q))
            )
            blocks = np.stack(
                [
                    -dqd / (2 * dt) + dqdd / dt**2,
                    dq - 2 * dqdd / dt**2,
                    dqd / (2 * dt) + dqdd / dt**2,
                ]
            ).ravel()
        else:
            blocks = np.zeros(0)
        _, Jg = self._goal_jac(Q[-1])
        row = self._clearance(Q, 1).group_row  # (G, 7)
        s = self.ps[self.group_where][:, None]
        data = np.concatenate(
            [
                self._v_data,
                blocks[self._torque_entries],
                blocks[self._rate_entries] * self._rate_sign,
                np.asarray(Jg).ravel(),
                np.concatenate([(1 - s) * row, s * row], axis=1).ravel(),
            ]
        )
        return np.bincount(self._jac_where, weights=data, minlength=self._jac_nnz)

    def hessian(self, x, lam_f: float, lam_g) -> np.ndarray:
        """The nonzeros of the upper triangle of ``∇²(λ_f f + λ_gᵀ g)`` (class docstring)."""
        n, dt, off = self.n, self.program.dt, self.offsets
        Q = np.asarray(x, dtype=float).reshape(n + 1, _NDOF)
        lam = np.asarray(lam_g, dtype=float).ravel()
        E, m = self.evaluated, len(self.evaluated)
        lam_rate = lam[off[2] : off[3]].reshape(-1, _NDOF) / dt
        mu = np.zeros((m, _NDOF))
        np.add.at(mu, self._pos_t, lam[off[1] : off[2]].reshape(-1, _NDOF))
        np.add.at(mu, self._pos_up, lam_rate)
        np.add.at(mu, self._pos_down, -lam_rate)
        if m:
            padded = np.vstack([Q[:1], Q, Q[-1:]])
            q3 = np.hstack([padded[E], padded[E + 1], padded[E + 2]])  # (m, 21)
            torque = self._torque_hess(q3, mu)[0].reshape(21, m, 21).transpose(1, 0, 2)
        else:
            torque = np.zeros(0)
        goal = self._goal_hess(Q[-1], lam[off[3] : off[4]])[0]
        # clearance: Σ_r λ_r ∇²φ_r pulled back through the centre Jacobians, per point,
        # with λ_r = λ_g w_r for a group's soft minimum (class docstring)
        d = self._clearance(Q, 2)
        lam_g = lam[off[4] :]
        lam_c = lam_g[self.group] * d.weights
        jc, grads, hessians = d.centre_jacobians, d.gradients, d.hessians
        pulled = jc.transpose(0, 2, 1) @ (lam_c[:, None, None] * hessians) @ jc  # (R, 7, 7)
        blocks = (self._per_point @ pulled.reshape(self.R, -1)).reshape(self.U, _NDOF, _NDOF)
        if self.soft is not None:
            # − β λ_g (Σ_r w_r ∇c_r ∇c_rᵀ − ∇h ∇hᵀ)
            spread = self._per_point @ (
                lam_c[:, None] * (d.row[:, :, None] * d.row[:, None, :]).reshape(self.R, -1)
            ) - self._group_per_point @ (
                lam_g[:, None]
                * (d.group_row[:, :, None] * d.group_row[:, None, :]).reshape(self.G, -1)
            )
            blocks -= self.soft * spread.reshape(self.U, _NDOF, _NDOF)
        G = np.bincount(
            self._per_centre,
            weights=(lam_c[:, None] * grads).ravel(),
            minlength=self._centre_size,
        ).reshape(-1, self.U)
        P = self._points(Q)
        second = self._centres_hess_map(P, G.T)[0].reshape(_NDOF, self.U, _NDOF)
        blocks += second.transpose(1, 0, 2)
        point = (self._point_weights[:, :, None, None] * blocks[None]).ravel()
        data = np.concatenate([float(lam_f) * self._cost_data, torque.ravel(), goal.ravel(), point])
        return np.bincount(
            self._hess_where, weights=data[self._hess_keep], minlength=self._hess_nnz
        )

    # ------------------------------------------------------------ the solver
    def _timed(self, what: str, function):
        def call(*args):
            began = time.perf_counter()
            out = function(*args)
            self.seconds[what] += time.perf_counter() - began
            self.counts[what] += 1
            return out

        return call

    def solver(self, x: ca.MX, f: ca.MX, settings: dict) -> ca.Function:
        """IPOPT's ``nlpsol`` on ``f(x)`` and these rows, the evaluations as Callbacks
        (kept on the round: CasADi holds no reference to a Python Callback)."""
        self.counts = {"g": 0, "jacobian": 0, "hessian": 0}
        self.seconds = {"g": 0.0, "jacobian": 0.0, "hessian": 0.0}
        dense_x, dense_g = ca.Sparsity.dense(self.nx, 1), ca.Sparsity.dense(self.ng, 1)
        jacobian = self._timed("jacobian", lambda x, g: self.jacobian(x))
        hessian = self._timed("hessian", lambda x, p, lf, lg: self.hessian(x, lf[0], lg))
        self._jac_cb = _Evaluation("jac_g", [dense_x, dense_g], self.jac_sparsity, jacobian)
        self._g_cb = _Evaluation(
            "g",
            [dense_x],
            dense_g,
            self._timed("g", self.constraints),
            self._jac_cb,
            self.jac_sparsity,
        )
        self._hess_cb = _Evaluation(
            "hess_lag",
            [dense_x, ca.Sparsity(0, 1), ca.Sparsity.dense(1, 1), dense_g],
            self.hess_sparsity,
            hessian,
        )
        nlp = {"x": x, "f": f, "g": self._g_cb(x)}
        return ca.nlpsol("trajectory", "ipopt", nlp, {**settings, "hess_lag": self._hess_cb})


class _Evaluation(ca.Callback):
    """A CasADi Callback around one of :class:`_IpoptRound`'s evaluations."""

    def __init__(self, name, inputs, output, evaluate, jacobian=None, jac_sparsity=None):
        ca.Callback.__init__(self)
        self._inputs, self._output, self._evaluate = inputs, output, evaluate
        self._jacobian, self._jac_sparsity = jacobian, jac_sparsity
        self.construct(name, {})

    def get_n_in(self):
        return len(self._inputs)

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return self._inputs[i]

    def get_sparsity_out(self, i):
        return self._output

    def has_jacobian(self):
        return self._jacobian is not None

    def get_jacobian(self, name, inames, onames, opts):
        return self._jacobian

    def has_jac_sparsity(self, oind, iind):
        return self._jac_sparsity is not None

    def get_jac_sparsity(self, oind, iind, symmetric):
        return self._jac_sparsity

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        # the nonzero buffers as numpy views, no DM: building a DM of the Jacobian's 45k
        # nonzeros took 0.4 ms a call, 12 % of table_clutter's solve (measured)
        empty = np.zeros(0)  # CasADi passes None for an input with no nonzeros
        values = self._evaluate(
            *(empty if v is None else np.frombuffer(v, dtype=float) for v in arg)
        )
        np.frombuffer(res[0], dtype=float)[:] = values
        return 0


def _torque_use(program: TrajectoryProgram, Q) -> tuple[np.ndarray, np.ndarray]:
    """Each knot's largest ``|τ_kj| / τ̄_j`` (N+1,) and each interval's largest torque rate
    over its (tightened) limit (N,)."""
    qd, qdd = finite_differences(Q, program.dt)
    tau = program._fast("torques", program._torques)(Q, qd, qdd)[0].T
    rate = np.diff(tau, axis=0) / program.dt
    return (
        (np.abs(tau) / program.torque_limits).max(axis=1),
        (np.abs(rate) / program.torque_rate_limits).max(axis=1),
    )


#: β (1/m) of the clearance rows' soft minimum in solve_ipopt (:class:`_IpoptRound`).
#: Measured on the three shown problems' warm starts, with _IPOPT_OPTIONS and near 15 cm:
#: 0.18 / 0.27 / 0.21 s (table_clutter, shelf, narrow_passage) against 0.55 / 1.09 / 0.69 s
#: with one row per sphere (3101 rows → 196 groups on table_clutter, IPOPT's own time
#: 6 → 1 ms an iteration), all valid under the grader, cost within 3 % of the per-sphere
#: rows'; β = 300 and 1000 needed a second or third round on shelf or narrow_passage
#: (their solutions cut between the checked points), 100 kept 5 mm more clearance than
#: asked (cost +8 % on table_clutter).
SOFT_MINIMUM: float | None = 500.0

#: IPOPT's options in solve_ipopt (measured on table_clutter's warm start, 2 shared cores:
#: the adaptive barrier 38 iterations against 66 monotone; MUMPS without its scaling
#: 0.58 s CPU in the linear solver against 0.78; a tolerance of 1e-4, or 1e-3 three times
#: in a row, 21 iterations against 38 and a cost 7 % above the 1e-8 optimum, 25 against 38
#: with the soft minimum and 3 % (the constraints still to 1e-4: every limit is tightened
#: by more, and the margin is 2 cm); SPRAL, also built in, was 3× slower than MUMPS, and
#: MUMPS's orderings within 10 % of the default)
_IPOPT_OPTIONS = {
    "mu_strategy": "adaptive",
    "tol": 1e-4,
    "acceptable_tol": 1e-3,
    "acceptable_iter": 3,
    "acceptable_constr_viol_tol": 1e-4,
    "mumps_scaling": 0,
    "mumps_permuting_scaling": 0,
}
#: ... and in a round after the first, from the last one's primal-dual point (shelf:
#: rounds 2 and 3 took 76 and 10 iterations against 113 and 143 from the primal point)
_RESTART_OPTIONS = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-5,
    "warm_start_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}


def solve_ipopt(
    program: TrajectoryProgram,
    initial,
    max_rounds: int = 4,
    near: float = 0.15,
    max_iter: int = 500,
    options: dict | None = None,
    warm_restart: bool = True,
    soft: float | None = SOFT_MINIMUM,
) -> IpoptResult:
    """IPOPT on the programme, warm-started at ``initial`` (N+1, 7).

    Round 1 keeps the clearance rows within ``margin + near`` at the checked points of
    ``initial`` (measured on table_clutter with the MX programme: ``near`` = 3 cm left
    753 rows violated after round 1 and took 3 rounds; 10 cm one round, 66 iterations;
    with the soft minimum, 10 cm took 3 rounds on shelf and 2 on narrow_passage, 15 cm one
    round on each: rows far from their group's minimum weigh nothing and cost only their
    evaluation);
    every velocity and goal row is in, and the torque and torque-rate rows of the knots
    (intervals) where one is above ``program.keep`` times its limit (none at four of the
    six warm starts: each torque row costs a 7 × 21 Jacobian and a 21 × 21 Hessian block
    an iteration, 8 and 16 ms for all 51 knots, measured). The constraints, their
    Jacobian and the exact Hessian of the Lagrangian are numpy evaluations of small
    mapped CasADi Functions with fixed sparsity (:class:`_IpoptRound` says why), handed
    to ``nlpsol`` as Callbacks. After each solve, every row at every checked point is
    evaluated and every segment certified free under the sphere model
    (:meth:`~labkit.geometry.arm_model.ArmSphereModel.edge_free`); rows below ``margin``
    that were left out, the near rows at the quarter points of a segment that is not
    certified, and the torque rows of knots whose left-out torque or rate broke its limit
    are added, and IPOPT runs again from the solution, up to ``max_rounds``; with
    ``warm_restart`` from its multipliers too (``_RESTART_OPTIONS``). With ``soft`` (1/m,
    default :data:`SOFT_MINIMUM`) the rows of each point and obstacle are one row, their
    soft minimum (:class:`_IpoptRound`); ``None`` keeps one row per sphere.
    """
    problem, n = program.problem, program.knots
    Q0 = problem.check_positions(initial, "initial").copy()
    Q0[0] = problem.start
    near = positive(near, "near", "m")
    a, b, s = program.point_a.copy(), program.point_b.copy(), program.point_s.copy()
    active = np.zeros((len(a), program.geometry.size), dtype=bool)
    nx = _NDOF * (n + 1)
    lbx = np.tile(problem.lower, n + 1)
    ubx = np.tile(problem.upper, n + 1)
    lbx[:_NDOF] = ubx[:_NDOF] = problem.start
    x = ca.MX.sym("x", nx)
    Qx = ca.reshape(x, _NDOF, n + 1)
    f = ca.sumsqr(Qx[:, 1:] - Qx[:, :-1])
    settings = {
        "print_time": False,
        "calc_lam_p": False,
        "ipopt": {"print_level": 0, "sb": "yes", "max_iter": int(max_iter), **_IPOPT_OPTIONS},
    }
    if options:
        settings["ipopt"].update(options)
    restart = {**settings, "ipopt": {**settings["ipopt"], **_RESTART_OPTIONS}}

    guess = Q0
    history, build, solve, iterations = [], 0.0, 0.0, 0
    status, certified = "not solved", False
    model = program.sphere_model
    level = np.zeros(n, dtype=int)  # checked points of segment k: multiples of 1/2^(level+1)
    torque_use, rate_use = _torque_use(program, guess)
    torque_knots = np.flatnonzero(torque_use >= program.keep)
    rate_knots = np.flatnonzero(rate_use >= program.keep)
    dual = None  # the last round's multipliers, by row or (point, obstacle) group
    columns = active.shape[1] if soft is None else program.obstacle_count
    for round_ in range(max_rounds):
        if round_ == 0:
            points = guess[a] * (1 - s[:, None]) + guess[b] * s[:, None]
            active |= program.point_clearances(points) < program.margin + near
        pi, ri = np.nonzero(active)
        started = time.perf_counter()
        rows = _IpoptRound(program, a, b, s, pi, ri, torque_knots, rate_knots, soft)
        groups = rows.group_point, rows.group_column
        start = {"x0": guess.ravel()}
        if dual is not None and warm_restart:
            # from the last round's primal-dual point (the new rows' multipliers 0)
            solver = rows.solver(x, f, restart)
            start["lam_x0"] = dual["x"]
            start["lam_g0"] = np.concatenate(
                [
                    dual["velocity"],
                    dual["torque"][torque_knots].ravel(),
                    dual["rate"][rate_knots].ravel(),
                    dual["goal"],
                    dual["clearance"][groups],
                ]
            )
        else:
            solver = rows.solver(x, f, settings)
        lbg, ubg = rows.bounds()
        built = time.perf_counter()
        out = solver(**start, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        done = time.perf_counter()
        off, lam = rows.offsets, np.asarray(out["lam_g"]).ravel()
        dual = {
            "x": np.asarray(out["lam_x"]).ravel(),
            "velocity": lam[off[0] : off[1]],
            "torque": np.zeros((n + 1, _NDOF)),
            "rate": np.zeros((n, _NDOF)),
            "goal": lam[off[3] : off[4]],
            "clearance": np.zeros((len(a), columns)),
        }
        dual["torque"][torque_knots] = lam[off[1] : off[2]].reshape(-1, _NDOF)
        dual["rate"][rate_knots] = lam[off[2] : off[3]].reshape(-1, _NDOF)
        dual["clearance"][groups] = lam[off[4] :]
        stats = solver.stats()
        status = stats["return_status"]
        iterations += int(stats["iter_count"])
        build += built - started
        solve += done - built
        guess = np.asarray(out["x"]).reshape(n + 1, _NDOF)
        # every row at every point, and the segments' certificates
        points = guess[a] * (1 - s[:, None]) + guess[b] * s[:, None]
        C = program.point_clearances(points)
        missing = (C < program.margin - 1e-6) & ~active
        free = np.array([model.edge_free(guess[k], guess[k + 1]).free for k in range(n)])
        # torque and rate rows left out and broken (beyond the tightened limit)
        torque_use, rate_use = _torque_use(program, guess)
        broken = (
            np.setdiff1d(np.flatnonzero(torque_use > 1), torque_knots).size
            + np.setdiff1d(np.flatnonzero(rate_use > 1), rate_knots).size
        )
        history.append(
            {
                "round": round_,
                "rows": int(len(pi)),
                "constraint_rows": int(rows.G),
                "torque_rows": _NDOF * int(len(torque_knots)),
                "rate_rows": _NDOF * int(len(rate_knots)),
                "missing_torque_knots": int(broken),
                "status": status,
                "iterations": int(stats["iter_count"]),
                "build_seconds": built - started,
                "solve_seconds": done - built,
                "evaluations": dict(rows.counts),
                "evaluation_seconds": {k: round(v, 4) for k, v in rows.seconds.items()},
                "missing_rows": int(missing.sum()),
                "uncertified": np.flatnonzero(~free).tolist(),
                "timings": {
                    k[len("t_wall_") :]: round(v, 4)
                    for k, v in stats.items()
                    if k.startswith("t_wall_") and v > 0
                },
            }
        )
        certified = bool(free.all())
        if not missing.any() and certified and not broken:
            break
        if broken:
            torque_knots = np.union1d(torque_knots, np.flatnonzero(torque_use >= program.keep))
            rate_knots = np.union1d(rate_knots, np.flatnonzero(rate_use >= program.keep))
        active |= missing | (missing.any(axis=1, keepdims=True) & (C < program.margin + near))
        bad = np.flatnonzero(~free)
        if len(bad):
            # Refining only the uncertified segments moves the cut along the path (shelf,
            # measured: segments 16–21, then 9–12, 5–7, 4, still failing after 4 rounds),
            # so every segment within `_REFINE_SPREAD` of one gets the points halfway
            # between its checked ones: 1/4 and 3/4, then the eighths, ...
            window = np.unique(
                np.clip(bad[:, None] + np.arange(-_REFINE_SPREAD, _REFINE_SPREAD + 1), 0, n - 1)
            )
            level[window] += 1
            extra_a = np.concatenate([np.full(2 ** (level[k] - 1), k) for k in window])
            extra_s = np.concatenate(
                [(2 * np.arange(2 ** (level[k] - 1)) + 1) / 2 ** (level[k] + 1) for k in window]
            )
            a = np.concatenate([a, extra_a])
            b = np.concatenate([b, extra_a + 1])
            s = np.concatenate([s, extra_s])
            extra = guess[extra_a] * (1 - extra_s[:, None]) + guess[extra_a + 1] * extra_s[:, None]
            near_rows = program.point_clearances(extra) < program.margin + near
            active = np.vstack([active, near_rows])
            dual["clearance"] = np.vstack([dual["clearance"], np.zeros((len(extra), columns))])
    return IpoptResult(
        positions=guess,
        status=status,
        iterations=iterations,
        build_seconds=build,
        solve_seconds=solve,
        rounds=len(history),
        clearance_rows=int(active.sum()),
        certified=certified,
        history=history,
    )

"""SCP's convex step on a :class:`~labkit.trajopt.program.TrajectoryProgram`.

The student's SCP (TrajOpt, Schulman et al. 2014): :func:`convex_step` (the programme's
:meth:`~labkit.trajopt.program.TrajectoryProgram.convex_step`) is TrajOpt's convex
subproblem at ``Q`` (exact quadratic cost, every constraint linearised, its violation
penalised in l1 with slack variables, a box trust region), one CasADi ``conic`` call
(:data:`QP_SOLVERS`); :meth:`~labkit.trajopt.program.TrajectoryProgram.merit` is the l1
merit ``f(Q) + μ · violation(Q)`` its accept test compares. :class:`ScpResult` is what the
loop returns so that the grader can recompute the merits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import scipy.sparse as sp

from labkit.returns import register_return_type
from labkit.robots.arm import DOF
from labkit.trajopt.casadi_numpy import _to_casadi
from labkit.trajopt.problem import finite_differences
from labkit.validation import positive

if TYPE_CHECKING:
    from labkit.trajopt.program import TrajectoryProgram

__all__ = ["QP_SOLVERS", "ConvexStep", "ScpResult", "convex_step"]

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


def _clearance_rows(program: TrajectoryProgram, Q, points, rows_mask=None):
    """Values (R,) and Jacobians (R, (N+1)·7) sparse of the clearance rows (point i,
    row r) where ``rows_mask`` (M, K) is True (default: within ``margin + near``)."""
    C = program.clearances(Q)
    mask = C < program.margin + program.near if rows_mask is None else rows_mask
    pi, ri = np.nonzero(mask)
    values = C[pi, ri]
    if not len(pi):
        return values, sp.csr_matrix((0, (program.knots + 1) * DOF)), (pi, ri)
    used = np.unique(pi)
    flat, jac = program._fast("centres_jac", program._centres_jac, len(used))(points[used])
    flat = np.asarray(flat)  # (3S, U)
    jac = np.asarray(jac).reshape(-1, len(used), DOF)  # (3S, U, 7)
    where = np.searchsorted(used, pi)
    spheres = program.row_sphere[ri]
    obstacles = program.row_obstacle[ri]
    grads = np.zeros((len(pi), 3))
    for o in np.unique(obstacles):
        sel = np.flatnonzero(obstacles == o)
        centre = np.stack([flat[3 * spheres[sel] + c, where[sel]] for c in range(3)])
        _, g = program._fast(f"dphi{o}", program._distance_grad[o], len(sel))(centre.T)
        grads[sel] = np.asarray(g).T
    # d c_s / d q at the point: (R, 3, 7)
    jc = np.stack([jac[3 * spheres + c, where] for c in range(3)], axis=1)
    row_jac = np.einsum("rc,rcj->rj", grads, jc)  # (R, 7)
    a, b, s = program.point_a[pi], program.point_b[pi], program.point_s[pi]
    data = np.concatenate([(1 - s)[:, None] * row_jac, s[:, None] * row_jac], axis=1)
    cols = np.concatenate(
        [a[:, None] * DOF + np.arange(DOF), b[:, None] * DOF + np.arange(DOF)], axis=1
    )
    rows = np.repeat(np.arange(len(pi)), 2 * DOF)
    J = sp.csr_matrix(
        (data.ravel(), (rows, cols.ravel())), shape=(len(pi), (program.knots + 1) * DOF)
    )
    return values, J, (pi, ri)


def _torque_linearisation(program: TrajectoryProgram, Q, knots=None):
    """Knot torques (N+1, 7) and their Jacobian ((N+1)·7, (N+1)·7) sparse, its rows
    those of ``knots`` only (default: every knot; the others' rows are zero)."""
    n, dt = program.knots, program.dt
    qd, qdd = finite_differences(Q, dt)
    tau = program._fast("torques", program._torques)(Q, qd, qdd)[0].T
    k = np.arange(n + 1) if knots is None else np.unique(knots).astype(int)
    if not len(k):
        return tau, sp.csr_matrix(((n + 1) * DOF, (n + 1) * DOF))
    dq, dqd, dqdd = (
        np.asarray(m).reshape(DOF, len(k), DOF).transpose(1, 0, 2)
        for m in program._fast("torque_jac", program.dynamics.jacobian, len(k))(Q[k], qd[k], qdd[k])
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
    r_idx = np.arange(DOF)
    for kk, col, block in blocks:
        rr = (kk[:, None, None] * DOF + r_idx[None, :, None]) + 0 * r_idx[None, None, :]
        cc = (col[:, None, None] * DOF + r_idx[None, None, :]) + 0 * r_idx[None, :, None]
        rows.append(rr.ravel())
        cols.append(cc.ravel())
        data.append(block.ravel())
    size = (n + 1) * DOF
    J = sp.csr_matrix(
        (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(size, size)
    )
    return tau, J


def convex_step(program: TrajectoryProgram, Q, radius: float, penalty: float) -> ConvexStep:
    """TrajOpt's convex subproblem at ``Q``, solved by one CasADi ``conic`` call
    (:meth:`TrajectoryProgram.convex_step`).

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
    Q = program._check(Q)
    x = Q.ravel()
    J, g, lo, hi, counts = _model_rows(program, Q)
    A, lba, uba, m = _slack_rows(program, J, g, lo, hi, counts["velocity"])
    H, h, lbx, ubx = _cost_and_bounds(program, x, m, radius, penalty)
    setup = time.perf_counter() - started

    qp_started = time.perf_counter()
    solution, status, success = _solve_qp(program.qp_solver, H, h, A, lba, uba, lbx, ubx)
    qp_seconds = time.perf_counter() - qp_started
    new, predicted, at_start = _model_merits(program, Q, solution[: x.size], J, g, lo, hi, penalty)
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


def _model_rows(program: TrajectoryProgram, Q):
    """Every row of the model at ``Q``: their Jacobian ``J`` (sparse), values ``g`` and
    bounds ``lo ≤ g + J d ≤ hi``, and how many rows of each group (velocity, torque,
    torque_rate, goal, clearance)."""
    points = program._interp @ Q
    blocks = _limit_rows(program, Q)  # (J, g, lower, upper) with lower/upper on g + J d
    blocks.append(_goal_rows(program, Q))
    cv, Jc, _ = _clearance_rows(program, Q, points)
    blocks.append((Jc, cv, np.full(len(cv), program.margin), np.full(len(cv), np.inf)))
    names = ("velocity", "torque", "torque_rate", "goal", "clearance")
    counts = {name: len(block[1]) for name, block in zip(names, blocks, strict=True)}
    J = sp.vstack([b[0] for b in blocks], format="csr")
    g = np.concatenate([b[1] for b in blocks])
    lo = np.concatenate([b[2] for b in blocks])
    hi = np.concatenate([b[3] for b in blocks])
    return J, g, lo, hi, counts


def _limit_rows(program: TrajectoryProgram, Q) -> list[tuple]:
    """The velocity rows (all) and the torque and torque-rate rows above ``keep`` times
    their limit, as ``(J, g, lower, upper)`` blocks."""
    n, dt = program.knots, program.dt
    x = Q.ravel()
    # velocities: (q_{k+1} − q_k) / dt, exact
    D = program._diff / dt
    v = D @ x
    vmax = np.tile(program.velocity_limits, n)
    # the torques' Jacobian only at the knots of the rows kept (table_clutter's warm
    # start keeps none: 8 ms a step less, measured)
    tau_f = program._fast("torques", program._torques)(Q, *finite_differences(Q, dt))[0].T.ravel()
    tmax = np.tile(program.torque_limits, n + 1)
    keep_t = np.flatnonzero(np.abs(tau_f) >= program.keep * tmax)
    rate = (program._diff @ tau_f) / dt
    rmax = np.tile(program.torque_rate_limits, n)
    keep_r = np.flatnonzero(np.abs(rate) >= program.keep * rmax)
    needed = np.concatenate([keep_t // DOF, keep_r // DOF, keep_r // DOF + 1])
    _, Jt = _torque_linearisation(program, Q, needed)
    Jr = (program._diff @ Jt) / dt
    return [
        (D, v, -vmax, vmax),
        (Jt[keep_t], tau_f[keep_t], -tmax[keep_t], tmax[keep_t]),
        (Jr[keep_r], rate[keep_r], -rmax[keep_r], rmax[keep_r]),
    ]


def _goal_rows(program: TrajectoryProgram, Q) -> tuple:
    """The goal box's rows and the approach cone's, linearised at the last knot."""
    n, size = program.knots, Q.size
    goal, Jg = (np.asarray(m) for m in program._goal_jac(Q[-1]))
    goal = goal.ravel()
    Jg_full = sp.csr_matrix(
        (
            Jg.ravel(),
            (
                np.repeat(np.arange(len(goal)), DOF),
                np.tile(n * DOF + np.arange(DOF), len(goal)),
            ),
        ),
        shape=(len(goal), size),
    )
    glo = np.concatenate(
        [program.goal_lower, [program.goal_cos] if program.goal_cos is not None else []]
    )
    ghi = np.concatenate([program.goal_upper, [np.inf] * (len(goal) - 3)])
    return Jg_full, goal, glo, ghi


def _slack_rows(program: TrajectoryProgram, J, g, lo, hi, velocity_rows: int):
    """The constraint matrix ``A`` over ``(d, t)`` and its bounds ``lba ≤ A (d, t) ≤ uba``,
    and ``m``, the slacks: one for each row that is not hard."""
    # Linear rows met at Q stay hard (TrajOpt keeps convex constraints as constraints;
    # d = 0 meets them, so the subproblem is feasible); every other row gets a slack.
    linear = np.zeros(len(g), dtype=bool)
    linear[:velocity_rows] = True
    hard = (linear | (program.penalise == "violated")) & (g >= lo) & (g <= hi)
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
    uba = np.concatenate([(hi - g)[hard], (his - gs)[upper_rows], np.full(len(lower_rows), np.inf)])
    return A, lba, uba, m


def _cost_and_bounds(program: TrajectoryProgram, x, m: int, radius: float, penalty: float):
    """The QP's cost ``½ zᵀ H z + hᵀ z`` over ``z = (d, t)`` and its bounds: the joint
    limits, the trust region, the start, ``t ≥ 0``."""
    problem, n = program.problem, program.knots
    # cost: ‖D0 (x + d)‖² + penalty Σ t  →  ½ dᵀ H d + hᵀ d
    D0 = program._diff
    H = 2 * (D0.T @ D0)
    H = sp.block_diag([H, sp.csr_matrix((m, m))], format="csc")
    h = np.concatenate([2 * (D0.T @ (D0 @ x)), np.full(m, penalty)])
    lower = np.tile(problem.lower, n + 1) - x
    upper = np.tile(problem.upper, n + 1) - x
    lbx = np.clip(lower, -radius, radius)
    ubx = np.clip(upper, -radius, radius)
    lbx[:DOF] = ubx[:DOF] = problem.start - x[:DOF]
    lbx = np.concatenate([lbx, np.zeros(m)])
    ubx = np.concatenate([ubx, np.full(m, np.inf)])
    return H, h, lbx, ubx


def _model_merits(program: TrajectoryProgram, Q, d, J, g, lo, hi, penalty: float):
    """``Q' = Q + d`` and the model's merit at ``Q'`` and at ``Q``."""
    problem = program.problem
    x = Q.ravel()
    # the model's violation at d, recomputed from the rows (not the solver's slacks)
    lin = g + J @ d
    model_violation = np.sum(np.maximum(lo - lin, 0) + np.maximum(lin - hi, 0))
    new = (x + d).reshape(Q.shape)
    start_violation = np.maximum(lo - g, 0) + np.maximum(g - hi, 0)
    limits0 = np.sum(np.maximum(problem.lower - Q, 0) + np.maximum(Q - problem.upper, 0))
    limits1 = np.sum(np.maximum(problem.lower - new, 0) + np.maximum(new - problem.upper, 0))
    start0 = np.abs(Q[0] - problem.start).sum()
    predicted = program.cost(new) + penalty * (model_violation + limits1)
    at_start = program.cost(Q) + penalty * (start_violation.sum() + limits0 + start0)
    return new, predicted, at_start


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

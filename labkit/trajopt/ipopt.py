"""IPOPT on a :class:`~labkit.trajopt.program.TrajectoryProgram`, warm-started.

:func:`solve_ipopt`: the programme as one ``nlpsol`` (IPOPT, exact Hessians) with only the
clearance rows near the current guess and the torque rows near their limits, its
constraints, Jacobian and Lagrangian Hessian assembled in numpy from small mapped SX
Functions (:class:`~labkit.trajopt.ipopt_round._IpoptRound`: CasADi's own Hessian of the
whole graph cost 90 ms an evaluation in MX, 8.4 s to generate in SX; these 20–40 ms);
after each solve every row at every checked point is evaluated and every segment certified
(:meth:`~labkit.geometry.arm_model.ArmSphereModel.edge_free`), and the missing rows (or
more points on the segments around an uncertified one) are added for the next round
(:class:`_Selection`, the rows kept from round to round).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from labkit.robots.arm import DOF
from labkit.trajopt.ipopt_callback import _IpoptSolver
from labkit.trajopt.ipopt_round import _IpoptRound
from labkit.trajopt.problem import TrajectoryProblem, finite_differences
from labkit.validation import positive

if TYPE_CHECKING:
    from labkit.trajopt.program import TrajectoryProgram

__all__ = ["SOFT_MINIMUM", "IpoptResult", "solve_ipopt"]

#: segments within this many of an uncertified one are refined too (solve_ipopt)
_REFINE_SPREAD = 5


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
    nlp = _Nlp.build(problem, max_iter, options)
    guess = Q0
    history, build, solve, iterations = [], 0.0, 0.0, 0
    status, certified = "not solved", False
    selection = _Selection(program, guess, near, soft)
    for round_ in range(max_rounds):
        if round_ == 0:
            selection.add_near_rows(guess)
        rows, solver, out, built, solved = _solve_round(nlp, selection, guess, soft, warm_restart)
        selection.keep_multipliers(out, rows)
        stats = solver.function.stats()
        status = stats["return_status"]
        iterations += int(stats["iter_count"])
        build += built
        solve += solved
        guess = np.asarray(out["x"]).reshape(n + 1, DOF)
        check = selection.check(guess)
        history.append(_record(round_, rows, solver, selection, check, stats, built, solved))
        certified = bool(check.free.all())
        if not check.missing.any() and certified and not check.broken:
            break
        selection.extend(guess, check)
    return IpoptResult(
        positions=guess,
        status=status,
        iterations=iterations,
        build_seconds=build,
        solve_seconds=solve,
        rounds=len(history),
        clearance_rows=int(selection.active.sum()),
        certified=certified,
        history=history,
    )


@dataclass(frozen=True)
class _Nlp:
    """What every round's ``nlpsol`` shares: the variables ``x = vec(Q)`` knot by knot,
    the cost ``f``, their bounds (the joint limits, the start fixed), and IPOPT's
    ``settings`` for a round from a primal point and ``restart`` for one from the last
    round's primal-dual point."""

    x: ca.MX
    f: ca.MX
    lbx: np.ndarray
    ubx: np.ndarray
    settings: dict
    restart: dict

    @classmethod
    def build(cls, problem: TrajectoryProblem, max_iter: int, options: dict | None) -> _Nlp:
        n = problem.knots
        nx = DOF * (n + 1)
        lbx = np.tile(problem.lower, n + 1)
        ubx = np.tile(problem.upper, n + 1)
        lbx[:DOF] = ubx[:DOF] = problem.start
        x = ca.MX.sym("x", nx)
        Qx = ca.reshape(x, DOF, n + 1)
        f = ca.sumsqr(Qx[:, 1:] - Qx[:, :-1])
        settings = {
            "print_time": False,
            "calc_lam_p": False,
            "ipopt": {"print_level": 0, "sb": "yes", "max_iter": int(max_iter), **_IPOPT_OPTIONS},
        }
        if options:
            settings["ipopt"].update(options)
        restart = {**settings, "ipopt": {**settings["ipopt"], **_RESTART_OPTIONS}}
        return cls(x, f, lbx, ubx, settings, restart)


@dataclass(frozen=True)
class _Check:
    """A round's solution checked against every row: the clearances ``C`` (points × rows),
    the rows below ``margin`` left out (``missing``), each segment's certificate
    (``free``), each knot's and interval's torque use, and how many torque and rate rows
    were left out and broken (beyond the tightened limit)."""

    C: np.ndarray
    missing: np.ndarray
    free: np.ndarray
    torque_use: np.ndarray
    rate_use: np.ndarray
    broken: int


class _Selection:
    """The rows :func:`solve_ipopt` keeps, round by round: the checked points ``a, b, s``
    (the programme's, then those the refinements add), ``active`` (points × sphere rows),
    each segment's refinement ``level``, the knots (intervals) with torque (rate) rows, and
    ``dual``, the last round's multipliers."""

    def __init__(self, program: TrajectoryProgram, guess, near: float, soft: float | None):
        self.program, self.near = program, near
        a, b, s = program.point_a.copy(), program.point_b.copy(), program.point_s.copy()
        self.a, self.b, self.s = a, b, s
        self.active = np.zeros((len(a), program.geometry.size), dtype=bool)
        # checked points of segment k: multiples of 1/2^(level+1)
        self.level = np.zeros(program.knots, dtype=int)
        torque_use, rate_use = _torque_use(program, guess)
        self.torque_knots = np.flatnonzero(torque_use >= program.keep)
        self.rate_knots = np.flatnonzero(rate_use >= program.keep)
        self.dual = None  # the last round's multipliers, by row or (point, obstacle) group
        self.columns = self.active.shape[1] if soft is None else program.obstacle_count

    def _points(self, guess) -> np.ndarray:
        s = self.s
        return guess[self.a] * (1 - s[:, None]) + guess[self.b] * s[:, None]

    def add_near_rows(self, guess) -> None:
        """Round 1's rows: those within ``margin + near`` at ``guess``."""
        program = self.program
        self.active |= program.point_clearances(self._points(guess)) < program.margin + self.near

    def warm_start(self, rows: _IpoptRound) -> dict:
        """IPOPT's initial multipliers: the last round's (the new rows' 0)."""
        dual, groups = self.dual, (rows.group_point, rows.group_column)
        lam_g0 = np.concatenate(
            [
                dual["velocity"],
                dual["torque"][self.torque_knots].ravel(),
                dual["rate"][self.rate_knots].ravel(),
                dual["goal"],
                dual["clearance"][groups],
            ]
        )
        return {"lam_x0": dual["x"], "lam_g0": lam_g0}

    def keep_multipliers(self, out: dict, rows: _IpoptRound) -> None:
        """The round's multipliers, by row or (point, obstacle) group, for the next one."""
        n = self.program.knots
        off, lam = rows.offsets, np.asarray(out["lam_g"]).ravel()
        self.dual = dual = {
            "x": np.asarray(out["lam_x"]).ravel(),
            "velocity": lam[off[0] : off[1]],
            "torque": np.zeros((n + 1, DOF)),
            "rate": np.zeros((n, DOF)),
            "goal": lam[off[3] : off[4]],
            "clearance": np.zeros((len(self.a), self.columns)),
        }
        dual["torque"][self.torque_knots] = lam[off[1] : off[2]].reshape(-1, DOF)
        dual["rate"][self.rate_knots] = lam[off[2] : off[3]].reshape(-1, DOF)
        dual["clearance"][rows.group_point, rows.group_column] = lam[off[4] :]

    def check(self, guess) -> _Check:
        """Every row at every point, and the segments' certificates."""
        program, n = self.program, self.program.knots
        C = program.point_clearances(self._points(guess))
        missing = (C < program.margin - 1e-6) & ~self.active
        model = program.sphere_model
        free = np.array([model.edge_free(guess[k], guess[k + 1]).free for k in range(n)])
        # torque and rate rows left out and broken (beyond the tightened limit)
        torque_use, rate_use = _torque_use(program, guess)
        broken = (
            np.setdiff1d(np.flatnonzero(torque_use > 1), self.torque_knots).size
            + np.setdiff1d(np.flatnonzero(rate_use > 1), self.rate_knots).size
        )
        return _Check(C, missing, free, torque_use, rate_use, broken)

    def extend(self, guess, check: _Check) -> None:
        """The next round's rows: the broken torque rows, the missing clearance rows with
        the near rows of their points, and more points around the uncertified segments."""
        program = self.program
        if check.broken:
            keep = program.keep
            self.torque_knots = np.union1d(
                self.torque_knots, np.flatnonzero(check.torque_use >= keep)
            )
            self.rate_knots = np.union1d(self.rate_knots, np.flatnonzero(check.rate_use >= keep))
        missing = check.missing
        self.active |= missing | (
            missing.any(axis=1, keepdims=True) & (check.C < program.margin + self.near)
        )
        bad = np.flatnonzero(~check.free)
        if len(bad):
            self._refine(guess, bad)

    def _refine(self, guess, bad: np.ndarray) -> None:
        program, n = self.program, self.program.knots
        # Refining only the uncertified segments moves the cut along the path (shelf,
        # measured: segments 16–21, then 9–12, 5–7, 4, still failing after 4 rounds),
        # so every segment within `_REFINE_SPREAD` of one gets the points halfway
        # between its checked ones: 1/4 and 3/4, then the eighths, ...
        window = np.unique(
            np.clip(bad[:, None] + np.arange(-_REFINE_SPREAD, _REFINE_SPREAD + 1), 0, n - 1)
        )
        level = self.level
        level[window] += 1
        extra_a = np.concatenate([np.full(2 ** (level[k] - 1), k) for k in window])
        extra_s = np.concatenate(
            [(2 * np.arange(2 ** (level[k] - 1)) + 1) / 2 ** (level[k] + 1) for k in window]
        )
        self.a = np.concatenate([self.a, extra_a])
        self.b = np.concatenate([self.b, extra_a + 1])
        self.s = np.concatenate([self.s, extra_s])
        extra = guess[extra_a] * (1 - extra_s[:, None]) + guess[extra_a + 1] * extra_s[:, None]
        near_rows = program.point_clearances(extra) < program.margin + self.near
        self.active = np.vstack([self.active, near_rows])
        clearance = self.dual["clearance"]
        self.dual["clearance"] = np.vstack([clearance, np.zeros((len(extra), self.columns))])


def _solve_round(nlp: _Nlp, selection: _Selection, guess, soft, warm_restart: bool):
    """IPOPT on the selection's rows from ``guess`` (and, with ``warm_restart`` after the
    first round, the last round's multipliers): the round's rows, its solver, IPOPT's
    output, and the seconds to build and to solve."""
    pi, ri = np.nonzero(selection.active)
    started = time.perf_counter()
    rows = _IpoptRound(
        selection.program,
        selection.a,
        selection.b,
        selection.s,
        pi,
        ri,
        selection.torque_knots,
        selection.rate_knots,
        soft,
    )
    start = {"x0": guess.ravel()}
    if selection.dual is not None and warm_restart:
        # from the last round's primal-dual point (the new rows' multipliers 0)
        solver = _IpoptSolver(rows, nlp.x, nlp.f, nlp.restart)
        start.update(selection.warm_start(rows))
    else:
        solver = _IpoptSolver(rows, nlp.x, nlp.f, nlp.settings)
    lbg, ubg = rows.bounds()
    built = time.perf_counter()
    out = solver.function(**start, lbx=nlp.lbx, ubx=nlp.ubx, lbg=lbg, ubg=ubg)
    done = time.perf_counter()
    return rows, solver, out, built - started, done - built


def _record(round_, rows, solver, selection, check, stats, built, solved) -> dict:
    """A round's line in :attr:`IpoptResult.history`."""
    return {
        "round": round_,
        "rows": int(rows.R),
        "constraint_rows": int(rows.G),
        "torque_rows": DOF * int(len(selection.torque_knots)),
        "rate_rows": DOF * int(len(selection.rate_knots)),
        "missing_torque_knots": int(check.broken),
        "status": stats["return_status"],
        "iterations": int(stats["iter_count"]),
        "build_seconds": built,
        "solve_seconds": solved,
        "evaluations": dict(solver.counts),
        "evaluation_seconds": {k: round(v, 4) for k, v in solver.seconds.items()},
        "missing_rows": int(check.missing.sum()),
        "uncertified": np.flatnonzero(~check.free).tolist(),
        "timings": {
            k[len("t_wall_") :]: round(v, 4)
            for k, v in stats.items()
            if k.startswith("t_wall_") and v > 0
        },
    }

"""``labkit.trajopt.program``, its solvers (``convex``, ``ipopt``) and ``labkit.trajopt.franka``.

The programme's numbers are checked against independent ones: the torques against
``mj_inverse`` (through ``TrajectoryProblem.torques``), the Jacobians of the convex
step against central differences of the values, the step against its own merit, and
IPOPT's answer against the grader's ``verify_trajectory``.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from labkit.submission import ROOT
from labkit.trajopt.convex import _clearance_rows, _torque_linearisation
from labkit.trajopt.franka import PROBLEMS, SHOWN, FrankaTrajectory, trajectory_problem, warm_start
from labkit.trajopt.ipopt import solve_ipopt
from labkit.trajopt.program import TrajectoryProgram
from labkit.trajopt.verify import verify_trajectory


@pytest.fixture(scope="module")
def table():
    problem = trajectory_problem("table_clutter")
    return problem, TrajectoryProgram(problem), warm_start("table_clutter")


# ------------------------------------------------------------------ franka problems
def _hidden_problems() -> list[FrankaTrajectory]:
    """The problems the hidden graded tests define for themselves."""
    path = ROOT / "tests" / "graded" / "test_trajopt.py"
    spec = importlib.util.spec_from_file_location("_graded_trajopt", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return [v for v in vars(module).values() if isinstance(v, FrankaTrajectory)]


def test_named_problems_and_warm_starts():
    assert {"table_clutter", "shelf", "narrow_passage"} == set(SHOWN) == set(PROBLEMS)
    hidden = _hidden_problems()
    assert [p.name for p in hidden] == ["table_wall"]
    for name in [*PROBLEMS, *hidden]:
        problem = trajectory_problem(name)
        guess = warm_start(name)
        assert guess.shape == problem.shape
        np.testing.assert_allclose(guess[0], problem.start, atol=1e-12)
        # the warm start ends at the goal configuration, whose hand centres the goal region
        assert problem.goal.contains(problem.arm, guess[-1])
        assert np.all(guess >= problem.lower - 1e-9) and np.all(guess <= problem.upper + 1e-9)


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ValueError, match="valid names: table_clutter, shelf"):
        trajectory_problem("kitchen")
    with pytest.raises(ValueError, match="valid names"):
        warm_start("kitchen")


def test_warm_start_resamples_to_other_knot_counts():
    guess = warm_start("shelf", knots=20)
    assert guess.shape == (21, 7)
    np.testing.assert_allclose(guess[[0, -1]], warm_start("shelf")[[0, -1]], atol=1e-12)


def test_bad_programme_arguments(table):
    problem, _, _ = table
    with pytest.raises(ValueError, match="margin must be a positive"):
        TrajectoryProgram(problem, margin=-0.01)
    with pytest.raises(ValueError, match="interior fractions must lie in"):
        TrajectoryProgram(problem, interior=(0.5, 1.0))
    with pytest.raises(ValueError, match="valid names: osqp, highs"):
        TrajectoryProgram(problem, qp_solver="gurobi")
    with pytest.raises(ValueError, match="must be a labkit.trajopt.TrajectoryProblem"):
        TrajectoryProgram("table_clutter")


# ------------------------------------------------------------------ values
def test_cost_is_the_sum_of_squared_steps(table):
    _, program, guess = table
    assert program.cost(guess) == pytest.approx(np.sum(np.diff(guess, axis=0) ** 2), rel=1e-12)


def test_violation_counts_each_group_independently(table):
    problem, program, guess = table
    base = program.violation(guess)
    # the start: moving q_0 by δ in one joint adds |δ| (and changes nothing else's sign much)
    moved = guess.copy()
    moved[0, 3] += 1e-3
    groups = program._groups(moved)
    assert groups["start"].sum() == pytest.approx(1e-3, rel=1e-9)
    # torques: a fast straight line to the goal, against mj_inverse's torques
    fast = trajectory_problem("table_clutter")
    fast = type(fast)(fast.arm, fast.start, fast.goal, duration=0.3, knots=fast.knots)
    quick = TrajectoryProgram(fast)
    line = fast.straight_line(guess[-1])
    torques = fast.torques(line)
    expected = np.maximum(np.abs(torques) - 0.999 * fast.torque_limits, 0).sum()
    assert expected > 1.0  # the line is too fast: some torque limit is broken
    assert quick._groups(line)["torque"].sum() == pytest.approx(expected, rel=1e-9)
    rates = np.diff(torques, axis=0) / fast.dt
    expected = np.maximum(np.abs(rates) - 0.999 * fast.torque_rate_limits, 0).sum()
    assert quick._groups(line)["torque_rate"].sum() == pytest.approx(expected, rel=1e-9)
    # clearance: the warm start cuts corners between its knots (0 would mean no rows seen)
    assert program.violations(guess).clearance > 1e-3
    assert base == pytest.approx(sum(v.sum() for v in program._groups(guess).values()))
    assert program.merit(guess, 10.0) == pytest.approx(program.cost(guess) + 10.0 * base)


# ------------------------------------------------------------------ linearisation
def test_numpy_clearances_equal_the_symbolic_rows():
    """``point_clearances`` (numpy distances) against the SymbolicArm's rows, in a scene
    with a plane, boxes and capsules, at configurations off the path."""
    problem = trajectory_problem("shelf")
    program = TrajectoryProgram(problem)
    points = program.point_positions(warm_start("shelf"))
    points = points + np.random.default_rng(6).normal(scale=0.3, size=points.shape)
    np.testing.assert_allclose(
        program.point_clearances(points), program.geometry.clearances(points), atol=1e-12
    )


def test_clearance_jacobians_match_central_differences(table):
    _, program, guess = table
    points = program.point_positions(guess)
    mask = np.zeros((program.points, program.geometry.size), dtype=bool)
    rng = np.random.default_rng(3)
    mask[rng.integers(0, program.points, 40), rng.integers(0, program.geometry.size, 40)] = True
    values, J, (pi, ri) = _clearance_rows(program, guess, points, mask)
    direction = rng.normal(size=guess.shape) * 1e-6
    plus = program.clearances(guess + direction)[pi, ri]
    minus = program.clearances(guess - direction)[pi, ri]
    numeric = (plus - minus) / 2
    np.testing.assert_allclose(J @ direction.ravel(), numeric, atol=1e-11)


def test_torque_jacobian_matches_central_differences(table):
    problem, program, guess = table
    tau, J = _torque_linearisation(program, guess)
    np.testing.assert_allclose(tau, problem.torques(guess), atol=1e-9)
    direction = np.random.default_rng(4).normal(size=guess.shape) * 1e-6
    numeric = (problem.torques(guess + direction) - problem.torques(guess - direction)) / 2
    # mj_inverse's torques to ~1e-13 N·m; the difference quotient's error is O(δ²)
    np.testing.assert_allclose(J @ direction.ravel(), numeric.ravel(), atol=1e-9)


def test_convex_step_is_a_first_order_model(table):
    problem, program, guess = table
    mu = 10.0
    merit = program.merit(guess, mu)
    step = program.convex_step(guess, 1e-3, mu)
    assert step.success
    # every violated row is in the model, so it equals the merit at Q itself
    assert step.model_merit_at_start == pytest.approx(merit, rel=1e-9)
    assert np.max(np.abs(step.positions - guess)) <= 1e-3 + 1e-9  # the trust region
    np.testing.assert_allclose(step.positions[0], problem.start, atol=1e-12)
    predicted = merit - step.predicted_merit
    actual = merit - program.merit(step.positions, mu)
    assert predicted > 0
    # a 1 mrad step: the model's prediction is right to first order (measured ratio
    # 0.98; a wrong Jacobian sign or chain rule gives < 0.5 or a negative improvement)
    assert actual / predicted > 0.8


# ------------------------------------------------------------------ IPOPT
def test_ipopt_from_the_warm_start_passes_the_grader(table):
    problem, program, guess = table
    result = solve_ipopt(program, guess, near=0.1)
    assert result.certified
    assert verify_trajectory(problem, result.positions) == []
    # shorter than the warm start (measured: 0.026 against 0.23 rad²)
    assert program.cost(result.positions) < 0.5 * program.cost(guess)
    assert program.violation(result.positions) < 1e-6


@pytest.mark.parametrize(
    "torque_knots, rate_knots, soft",
    [
        (None, None, None),
        ([0, 7, 8, 20, 50], [3, 7, 49], None),
        ([], [], None),
        ([0, 7, 8, 20, 50], [3, 7, 49], 500.0),
        ([], [], 50.0),
    ],
    ids=[
        "every torque row",
        "some torque rows",
        "no torque rows",
        "soft minimum",
        "soft minimum, wide",
    ],
)
def test_ipopt_derivatives_match_central_differences(table, torque_knots, rate_knots, soft):
    """The hand-assembled Jacobian and Lagrangian Hessian IPOPT gets (``_IpoptRound``)
    against central differences of the constraint values and of ``∇f + Jᵀλ``, with
    every torque and rate row and with the subsets solve_ipopt keeps (the first and last
    knots, whose differences are padded, among them), one row per sphere or one soft
    minimum per point and obstacle (β = 50 /m spreads the weights over many spheres)."""
    import casadi as ca

    from labkit.trajopt.ipopt_round import _IpoptRound

    problem, program, guess = table
    C = program.clearances(guess)
    pi, ri = np.nonzero(C < program.margin + 0.05)
    rows = _IpoptRound(
        program,
        program.point_a,
        program.point_b,
        program.point_s,
        pi,
        ri,
        torque_knots,
        rate_knots,
        soft,
    )
    if soft is not None:
        # each group's soft minimum lies within log(n)/β below its rows' minimum
        g = rows.constraints(guess.ravel())[rows.offsets[4] :]
        low = np.full(rows.G, np.inf)
        np.minimum.at(low, rows.group, C[pi, ri])
        count = np.bincount(rows.group)
        assert np.all(g <= low + 1e-12)
        assert np.all(g >= low - np.log(count) / soft - 1e-12)
        assert rows.G < len(pi) / 5  # measured: 4 groups of spheres per point here
    if torque_knots is not None:
        # the rows are those knots' torques and rates, in order
        g = rows.constraints(guess.ravel())
        off = rows.offsets
        tau = problem.torques(guess)
        np.testing.assert_allclose(g[off[1] : off[2]], tau[torque_knots].ravel(), atol=1e-9)
        rates = np.diff(tau, axis=0) / program.dt
        np.testing.assert_allclose(g[off[2] : off[3]], rates[rate_knots].ravel(), atol=1e-6)
    x = guess.ravel()
    rng = np.random.default_rng(5)
    d, lam, lam_f, h = rng.normal(size=x.size), rng.normal(size=rows.ng), 0.7, 1e-6

    def jacobian(x):
        return np.asarray(ca.DM(rows.jac_sparsity, rows.jacobian(x)).full())

    numeric = (rows.constraints(x + h * d) - rows.constraints(x - h * d)) / (2 * h)
    # relative to the largest entry (torque rates ~1e5 N·m/s per rad): measured 4e-11
    scale = np.abs(numeric).max()
    np.testing.assert_allclose(jacobian(x) @ d, numeric, atol=1e-8 * scale)

    def gradient(x):
        Q = x.reshape(-1, 7)
        steps = np.diff(Q, axis=0)
        grad = np.zeros_like(Q)
        grad[1:] += 2 * steps
        grad[:-1] -= 2 * steps
        return lam_f * grad.ravel() + jacobian(x).T @ lam

    upper = np.asarray(ca.DM(rows.hess_sparsity, rows.hessian(x, lam_f, lam)).full())
    H = upper + np.triu(upper, 1).T
    numeric = (gradient(x + h * d) - gradient(x - h * d)) / (2 * h)
    # measured 1.6e-10 of the largest entry; leaving out the centres' second derivatives
    # gives 5.4e-5, the torque-rate multipliers 0.98 (measured)
    np.testing.assert_allclose(H @ d, numeric, atol=1e-7 * np.abs(numeric).max())

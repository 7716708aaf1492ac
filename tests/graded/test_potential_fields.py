"""Graded tests of notebook 02: potentials, forces and reactive controllers of the Franka.

Forces are compared with finite differences of the potentials as the grader
writes them; closed-loop tests run in MuJoCo under :func:`labkit.reactive.simulate`,
which the grader owns: the submission gets the state each millisecond and an
arm of its own, returns a joint command, and the grader's own arm and
:class:`labkit.reactive.ClearanceMonitor` measure where the robot went and how
close it came to the obstacles. Every placement is fixed (no randomness).

A test whose function relies on other functions of the submission (the
controllers on the forces, ``descend_2d`` on ``field_2d``) checks those first
with :func:`~labkit.grading.checks.prerequisite`, so a wrong force says "fix
attractive_force first" instead of failing every controller for a reason it
does not name. Closed loops are as short as the reference needs (its time to
the goal is written next to each duration).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import labkit
from labkit import reactive
from labkit.grading.checks import difference_quotient, fmt, graded_with, returned_array
from labkit.grading.loops import QD, Command, Q, at_time, closed_loop
from labkit.world2d import Circle, Rect, World2D


@pytest.fixture
def pf():
    """The implementation being graded (``LABKIT_SUBMISSION``)."""
    return labkit.exercise("potential_fields")


# ------------------------------------------------------ grader's potentials
def _u_att(q, goal, k, switch):
    r = float(np.linalg.norm(np.asarray(q) - goal))
    return k * r * r / 2 if r <= switch else k * switch * (r - switch / 2)


def _u_rep(d, k, reach):
    d = max(d, 1e-3)
    return 0.0 if d > reach else k / 2 * (1 / d - 1 / reach) ** 2


def _u_limits(q, lower, upper, k, reach):
    return sum(
        _u_rep(a, k, reach) + _u_rep(b, k, reach) for a, b in zip(q - lower, upper - q, strict=True)
    )


def _scalar(value, what: str, finite: bool = True) -> float:
    array = returned_array(value, what, (), finite=finite)
    return float(array)


def _close(got, expected, rtol) -> bool:
    return bool(np.abs(got - expected).max() < rtol * max(1.0, np.abs(expected).max()))


# ------------------------------------------- checks shared with dependants
ATT_CASES = [  # (q, goal, gain, threshold)
    (np.array([0.3, -0.2]), np.array([1.0, 0.5]), 2.0, np.inf),
    (np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.0, 0.0]), 5.0, 0.5),  # quadratic zone
    (np.array([3.0, -1.0, 2.0]), np.array([0.5, 0.5, 0.5]), 1.5, 0.8),  # conic zone
    (np.array([4.0, 4.0]), np.array([1.0, 1.0]), 0.7, 2.0),  # conic zone
]


def _check_attractive_force(pf) -> None:
    for q, goal, k, switch in ATT_CASES:
        got = returned_array(
            pf.attractive_force(q.copy(), goal.copy(), k, switch), "attractive_force", q.shape
        )
        expected = -difference_quotient(lambda x, g=goal, k=k, s=switch: _u_att(x, g, k, s), q)
        zone = "quadratic" if np.linalg.norm(q - goal) <= switch else "conic"
        hint = (
            " The sign is flipped: the force must point towards the goal (it is minus the "
            "gradient: down the potential)."
            if np.allclose(got, -expected, atol=1e-5)
            else f" Revisit the gradient of the {zone} part."
        )
        assert np.abs(got - expected).max() < 1e-5, (
            f"at q = {fmt(q)} (goal {fmt(goal)}, gain {k}, threshold {switch}) the force should be "
            f"-∇U = {fmt(expected)}, got {fmt(got)}.{hint}"
        )


def _repulsion_world() -> World2D:
    return World2D(
        (0, 0),
        (10, 10),
        [Circle((4.0, 5.0), 1.0, "disc"), Rect((6.5, 2.0), (8.0, 3.0), "block")],
        "repulsion",
    )


def _check_repulsive_force(pf) -> None:
    world = _repulsion_world()
    k, reach = 0.8, 1.5
    points = [(5.3, 5.4), (4.0, 6.6), (2.5, 4.1), (7.2, 3.6), (8.5, 1.5), (9.5, 9.0), (1.0, 1.0)]
    for p in map(np.array, points):
        for obstacle in world.obstacles:
            d, g = obstacle.distance_and_gradient(p[None])
            got = returned_array(
                pf.repulsive_force(float(d[0]), g[0].copy(), k, reach), "repulsive_force", (2,)
            )

            def potential(x, obstacle=obstacle):
                return _u_rep(float(obstacle.distance_and_gradient(x[None])[0][0]), k, reach)

            expected = -difference_quotient(potential, p)
            where = f"at p = {fmt(p)}, D = {d[0]:.3f} from the {obstacle.name} (Q* = {reach})"
            if d[0] > reach:
                assert np.allclose(got, 0, atol=1e-12), (
                    f"{where} the obstacle is beyond the influence distance: the force must be 0, "
                    f"got {fmt(got)}"
                )
                continue
            assert np.dot(got, g[0]) > 0, (
                f"{where} the force {fmt(got)} does not point away from the obstacle "
                f"(∇D = {fmt(g[0])})"
            )
            if _close(got, expected, 1e-4):
                continue
            # the same direction but a size off by a power of D: the chain rule of 1/D
            ratio = float(np.linalg.norm(got) / np.linalg.norm(expected))
            power = math.log(ratio) / math.log(d[0]) if d[0] != 1 else 0.0
            hint = (
                f" Its size is off by a factor D^{round(power):d}: revisit the derivative "
                "of 1/D (chain rule)."
                if abs(power - round(power)) < 1e-3 and round(power) != 0
                else ""
            )
            raise AssertionError(
                f"{where} the force should be -∇U = {fmt(expected)}, got {fmt(got)}.{hint}"
            )


def _check_field_2d(pf) -> None:
    world = labkit.world2d.make_world("forest", seed=3)
    goal = world.goal
    gains = dict(attractive_gain=1.2, threshold=2.5, repulsive_gain=0.7, influence=1.2)
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 12:
        p = rng.uniform(0.5, 9.5, size=2)
        if not world.is_free(p):
            continue
        got = returned_array(pf.field_2d(world, p.copy(), goal.copy(), **gains), "field_2d", (2,))

        def potential(x):
            total = _u_att(x, goal, gains["attractive_gain"], gains["threshold"])
            for obstacle in world.obstacles:
                d = float(obstacle.distance_and_gradient(x[None])[0][0])
                total += _u_rep(d, gains["repulsive_gain"], gains["influence"])
            return total

        expected = -difference_quotient(potential, p)
        assert _close(got, expected, 1e-4), (
            f"at p = {fmt(p)} in the forest world the total force should be {fmt(expected)}, "
            f"got {fmt(got)}: it is the attraction plus one repulsion for every obstacle "
            "(each obstacle of world.obstacles gives its own distance and gradient)"
        )
        checked += 1


JOINT_LIMITS = (np.array([-1.0, -2.0, 0.0]), np.array([1.0, 0.5, 3.0]), 0.05, 0.3)


def _check_joint_limit_force(pf) -> None:
    lower, upper, k, reach = JOINT_LIMITS
    for q in ([-0.9, 0.35, 1.5], [0.95, -1.95, 0.1], [0.0, -0.5, 2.8]):
        q = np.array(q)
        got = returned_array(
            pf.joint_limit_force(q.copy(), lower.copy(), upper.copy(), k, reach),
            "joint_limit_force",
            (3,),
        )
        expected = -difference_quotient(lambda x: _u_limits(x, lower, upper, k, reach), q)
        assert _close(got, expected, 1e-4), (
            f"at q = {fmt(q)} (limits {fmt(lower)} … {fmt(upper)}, Q* = {reach}) the force should "
            f"be {fmt(expected)}, got {fmt(got)}: push up from the lower limit, down from the upper"
        )


def _check_prediction(pf) -> None:
    gradient = np.array([0.0, 0.6, 0.8])
    for velocity, ttc in [(np.array([0, 0.3, 0.4]), 0.4 / 0.5), (np.array([0, -1.0, 0]), math.inf)]:
        got = _scalar(
            pf.time_to_collision(0.4, gradient, velocity), "time_to_collision", finite=False
        )
        ok = (math.isinf(got) and math.isinf(ttc)) or abs(got - ttc) < 1e-9
        assert ok, (
            f"an obstacle at D = 0.4 m moving with {fmt(velocity)} (∇D = {fmt(gradient)}) "
            f"collides after {ttc:g} s, got {got:g}"
        )
    got = _scalar(
        pf.predicted_distance(0.4, gradient, np.array([0, 0.3, 0.4]), 0.2), "predicted_distance"
    )
    assert abs(got - 0.3) < 1e-9, (
        f"closing at 0.5 m/s, 0.2 s ahead D = 0.4 m becomes 0.3 m, got {got:g}"
    )
    got = _scalar(
        pf.predicted_distance(0.4, gradient, np.array([0, -1.0, 0]), 0.2), "predicted_distance"
    )
    assert abs(got - 0.4) < 1e-9, f"a receding obstacle must not change the distance, got {got:g}"


# ------------------------------------------------- the grader's own helpers
# A test of a function that builds on other exercise functions runs with these in their place
# (graded_with): a wrong force costs the force's tests, not every controller's.
def _grader_attractive_force(q, q_goal, gain, threshold=np.inf):
    offset = np.asarray(q, dtype=float) - np.asarray(q_goal, dtype=float)
    r = math.sqrt(float(offset @ offset))
    return -(gain if r <= threshold else gain * threshold / r) * offset


def _grader_repulsive_force(distance, gradient, gain, influence):
    g = np.asarray(gradient, dtype=float)
    if distance > influence:
        return 0.0 * g
    return g * (gain * (1.0 / distance - 1.0 / influence) / (distance * distance))


def _grader_field_2d(world, p, goal, **gains):
    total = _grader_attractive_force(p, goal, gains["attractive_gain"], gains["threshold"])
    for obstacle in world.obstacles:
        d, g = obstacle.distance_and_gradient(np.asarray(p, dtype=float)[None])
        total = total + _grader_repulsive_force(
            float(d[0]), g[0], gains["repulsive_gain"], gains["influence"]
        )
    return total


def _grader_joint_limit_force(q, lower, upper, gain, influence):
    q = np.asarray(q, dtype=float)
    up = [_grader_repulsive_force(float(d), 1.0, gain, influence) for d in q - lower]
    down = [_grader_repulsive_force(float(d), 1.0, gain, influence) for d in upper - q]
    return np.array(up, dtype=float) - np.array(down, dtype=float)


def _grader_predicted_distance(distance, gradient, obstacle_velocity, horizon):
    approach = float(np.dot(np.asarray(gradient, float), np.asarray(obstacle_velocity, float)))
    return float(distance) - horizon * approach if approach > 0 else float(distance)


#: the exercise functions others build on, and the grader's version of each
GRADER = {
    "attractive_force": _grader_attractive_force,
    "repulsive_force": _grader_repulsive_force,
    "field_2d": _grader_field_2d,
    "joint_limit_force": _grader_joint_limit_force,
    "predicted_distance": _grader_predicted_distance,
}
#: the grader's check of each: a submission's own that passes it is kept
CHECKS = {
    "attractive_force": _check_attractive_force,
    "repulsive_force": _check_repulsive_force,
    "field_2d": _check_field_2d,
    "joint_limit_force": _check_joint_limit_force,
    "predicted_distance": _check_prediction,
}
FORCES = ("attractive_force", "repulsive_force")
WHOLE_BODY = (*FORCES, "joint_limit_force")


def _graded_with(pf, *functions: str):
    """The block runs with the grader's versions of those of ``functions`` that fail their
    own check in place of the submission's."""
    checks = {name: CHECKS[name] for name in functions}
    return graded_with(pf, checks, **{name: GRADER[name] for name in functions})


# ---------------------------------------------------------- attractive
@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_attractive_potential(pf):
    """attractive_potential: quadratic near the goal, conic beyond the threshold"""
    for q, goal, k, switch in ATT_CASES:
        got = _scalar(
            pf.attractive_potential(q.copy(), goal.copy(), k, switch), "attractive_potential"
        )
        expected = _u_att(q, goal, k, switch)
        zone = "quadratic" if np.linalg.norm(q - goal) <= switch else "conic"
        assert abs(got - expected) < 1e-9 * max(1, abs(expected)), (
            f"attractive_potential(q={fmt(q)}, goal={fmt(goal)}, gain={k}, threshold={switch}) "
            f"should be {expected:.6g} (the {zone} part), got {got:.6g}"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_attractive_force_is_minus_gradient(pf):
    """attractive_force equals -∇U_att (finite differences) and points at the goal"""
    _check_attractive_force(pf)


# ----------------------------------------------------------- repulsive
@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_repulsive_potential(pf):
    """repulsive_potential: ½k(1/D − 1/Q*)² inside the influence distance, 0 beyond"""
    for d, k, reach in [(0.5, 1.0, 2.0), (0.05, 0.01, 0.2), (1.99, 3.0, 2.0), (2.5, 1.0, 2.0)]:
        got = _scalar(pf.repulsive_potential(d, k, reach), "repulsive_potential")
        expected = _u_rep(d, k, reach)
        assert abs(got - expected) < 1e-9 * max(1.0, expected), (
            f"repulsive_potential(distance={d}, gain={k}, influence={reach}) should be "
            f"{expected:.6g}, got {got:.6g}"
            + (" (beyond the influence distance the obstacle is ignored)" if d > reach else "")
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_repulsive_force_is_minus_gradient(pf):
    """repulsive_force equals -∇U_rep near a disc and a box, points away, is 0 beyond Q*"""
    _check_repulsive_force(pf)


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_field_2d(pf):
    """field_2d sums the attraction and one repulsion per obstacle"""
    with _graded_with(pf, *FORCES):
        _check_field_2d(pf)


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_descend_2d(pf):
    """descend_2d reaches the goal around a disc, in steps no longer than max_move"""
    with _graded_with(pf, *FORCES, "field_2d"):
        world = World2D((0, 0), (10, 10), [Circle((5.0, 5.3), 1.0, "disc")], "disc")
        start, goal = np.array([1.0, 5.0]), np.array([9.0, 5.0])
        gains = dict(attractive_gain=1.0, threshold=2.0, repulsive_gain=1.0, influence=1.0)
        path = returned_array(
            pf.descend_2d(
                world,
                start.copy(),
                goal.copy(),
                step=0.05,
                max_steps=3000,
                tolerance=0.05,
                max_move=0.1,
                **gains,
            ),
            "descend_2d",
            (None, 2),
        )
        assert np.allclose(path[0], start), (
            f"the path must start at the start {fmt(start)}, got {fmt(path[0])} (if your loop "
            "changes a point in place after storing it, every stored point changes with it)"
        )
        assert len(path) > 1, f"the path is the start only, {fmt(start)}: no step was taken"
        # the first step follows the field (the grader's own, by finite differences), shortened
        force = -difference_quotient(
            lambda x: (
                _u_att(x, goal, 1.0, 2.0)
                + _u_rep(float(world.obstacles[0].distance_and_gradient(x[None])[0][0]), 1.0, 1.0)
            ),
            start,
        )
        first = 0.05 * force
        first *= min(1.0, 0.1 / np.linalg.norm(first))
        assert np.allclose(path[1] - path[0], first, atol=1e-6), (
            f"the first step from {fmt(start)} should be step · F = {fmt(first)} (shortened to "
            f"max_move if longer), got {fmt(path[1] - path[0])}"
        )
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert steps.max() <= 0.1 + 1e-9, (
            f"a step of {steps.max():.3g} is longer than max_move = 0.1"
        )
        assert np.linalg.norm(path[-1] - goal) < 0.05, (
            f"the descent stopped at {fmt(path[-1])}, {np.linalg.norm(path[-1] - goal):.3f} from the goal "
            f"{fmt(goal)}, after {len(path) - 1} steps (tolerance 0.05)"
        )
        hits = world.in_collision_batch(path)
        assert not hits.any(), f"the path enters the disc at {fmt(path[np.argmax(hits)])}"


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_project_onto_constraints(pf):
    """project_onto_constraints: A F_proj = 0 and F − F_proj is orthogonal to the allowed motions"""
    rng = np.random.default_rng(7)
    cases = [(pf.unicycle_constraint(np.array([0.0, 0.0, 0.7])), np.array([1.0, 0.5, 0.2]))]
    cases += [(rng.normal(size=(2, 5)), rng.normal(size=5)) for _ in range(3)]
    for A, F in cases:
        A = np.asarray(A, dtype=float)
        got = returned_array(
            pf.project_onto_constraints(A.copy(), F.copy()), "project_onto_constraints", F.shape
        )
        residual = np.abs(A @ got).max()
        assert residual < 1e-9, (
            f"for A = {fmt(A)} and F = {fmt(F)}, A F_proj should be 0 (the constraint holds), "
            f"got {fmt(A @ got)}. The projection removes the part of F that the constraints "
            "forbid — its component in the span of A's rows, measured with the metric those "
            "rows define (they need not be orthonormal)."
        )
        # F - F_proj must lie in the row space of A: the closest admissible vector
        null = np.linalg.svd(A)[2][A.shape[0] :]
        off = np.abs(null @ (F - got)).max()
        assert off < 1e-9, (
            f"for A = {fmt(A)} and F = {fmt(F)}, F_proj = {fmt(got)} satisfies the constraint but "
            "is not the closest such vector to F: what you remove from F must be a combination "
            "of A's rows (an orthogonal projection), nothing of the allowed motions"
        )


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_joint_limit_force(pf):
    """joint_limit_force equals -∇ of a repulsive potential at each limit"""
    with _graded_with(pf, "repulsive_force"):
        _check_joint_limit_force(pf)


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_point_forces_to_torques(pf):
    """point_forces_to_torques: τ = Σ J_p(q)ᵀ f for forces at points on the arm"""
    grader, student = labkit.load_arm("empty"), labkit.load_arm("empty")
    rng = np.random.default_rng(11)
    for _ in range(3):
        q = grader.random_configuration(rng)
        bodies = ["link4", "link6", "hand"]
        points = np.array(
            [grader.body_pose(q, b)[0] + rng.normal(scale=0.05, size=3) for b in bodies]
        )
        forces = rng.normal(size=(3, 3))
        got = returned_array(
            pf.point_forces_to_torques(
                student, q.copy(), list(bodies), points.copy(), forces.copy()
            ),
            "point_forces_to_torques",
            (7,),
        )
        expected = sum(
            grader.point_jacobian(q, b, p).T @ f
            for b, p, f in zip(bodies, points, forces, strict=True)
        )
        assert np.abs(got - expected).max() < 1e-8, (
            f"at q = {fmt(q)} the torques should be {fmt(expected)}, got {fmt(got)}: each "
            "force acts on the joints through the Jacobian of its own point (virtual work)"
        )


@pytest.mark.points(1)
@pytest.mark.time_limit(10)
def test_time_to_collision_and_prediction(pf):
    """time_to_collision and predicted_distance for approaching and receding obstacles"""
    _check_prediction(pf)


# --------------------------------------------------------- closed loops
# Time limits: isolated, a closed loop costs the reference ~0.5 s per simulated second on a quiet
# machine and over 3 s per simulated second with a load of 7 on 2 cores (measured); the limits
# allow 10 s per simulated second, at least 20 s: an endless loop is still stopped within 30 s.
def _check_run(run: reactive.Run, what: str, clearance: bool = True, reach: bool = True) -> None:
    """Feedback on a run: collisions first, then the goal."""
    if clearance and run.min_clearance <= 0:
        k = int(np.argmin(run.clearance))
        robot, obstacle = run.closest[k]
        raise AssertionError(
            f"{what}: the arm touched the obstacle at t = {run.t[k]:.3f} s ({robot} and {obstacle}, "
            f"penetration {-run.clearance[k] * 1000:.1f} mm)"
        )
    if reach and not run.reached:
        error = run.goal_error
        status = "it stopped (a local minimum?)" if run.stalled else "it was still moving"
        raise AssertionError(
            f"{what}: the end effector did not reach the goal {fmt(run.goal)} within "
            f"{run.t[-1]:.1f} s; it ended {error[-1]:.3f} m away (tolerance {run.tolerance} m, "
            f"closest {error.min():.3f} m) and {status}"
        )


def _command(function, what: str):
    def convert(*args, **kwargs):
        return returned_array(function(*args, **kwargs), what, (7,))

    return convert


def _ball_case(x_offset):
    arm = labkit.load_arm("empty")
    x0 = arm.fk(arm.home)[0]
    goal = x0 + np.array([0.0, 0.4, -0.1])
    ball = (x0 + goal) / 2 + np.array(x_offset)
    return goal, ball


POINT_GAINS = dict(attractive_gain=30.0, threshold=0.15, repulsive_gain=0.005, influence=0.2)
TORQUE_GAINS = dict(
    attractive_gain=600.0, threshold=0.15, repulsive_gain=0.1, influence=0.2, damping=10.0
)
# Reference time to the goal (tolerance 2 cm): velocity 1.35 s / 1.33 s, torque 0.82 s /
# 0.76 s (visible / hidden ball), so the runs last 2.0 s and 1.5 s.
POINT_SECONDS = {"velocity": 2.0, "torque": 1.5}


def _point_obstacle_run(pf, mode: str, offset) -> tuple[reactive.Run, np.ndarray]:
    goal, ball = _ball_case(offset)
    obstacles = [labkit.Sphere(ball, 0.03, name="ball")]
    actuation = "position" if mode == "velocity" else "torque"
    sim = labkit.load_arm("empty", obstacles=obstacles, actuation=actuation)
    student = labkit.load_arm("empty", obstacles=obstacles, actuation=actuation)
    points = ball[None]
    if mode == "velocity":
        name, args, gains = "velocity_controller", (student, Q, goal, points), POINT_GAINS
    else:
        name, args, gains = "torque_controller", (student, Q, QD, goal, points), TORQUE_GAINS
    controller = Command(getattr(pf, name), name, (7,), args, gains)
    run = closed_loop(
        reactive.simulate,
        sim,
        controller,
        POINT_SECONDS[mode],
        goal,
        mode=mode,
        obstacles=["ball"],
        tolerance=0.02,
    )
    return run, ball


def _check_torque_terms(pf) -> None:
    """The two terms a torque command adds to the field, judged at the goal with no obstacle
    in reach (the field is then zero): gravity compensation at rest, damping in motion.

    Measured in the closed loop of the visible test: without g(q) the hand sags 4–5 cm below
    the goal (mean vertical error −49 mm over 1.0–1.5 s, never within the 2 cm tolerance);
    without damping the arm still moves at 0.5 rad/s one second in (the reference 0.13)
    and settles only through the simulated joints' own friction, 0.7 s later.
    """
    grader = labkit.load_arm("empty", actuation="torque")
    student = labkit.load_arm("empty", actuation="torque")
    q = grader.home + np.array([0.2, 0.1, -0.1, -0.2, 0.1, 0.2, -0.1])
    x = grader.fk(q)[0]
    far = (x + np.array([0.0, 0.0, 1.0]))[None]  # 1 m away, beyond the influence distance
    command = _command(pf.torque_controller, "torque_controller")
    gravity = grader.gravity_torques(q)
    at_rest = command(student, q.copy(), np.zeros(7), x.copy(), far.copy(), **TORQUE_GAINS)
    where = (
        f"with the end effector at its goal, no obstacle within reach and the arm at rest "
        f"(q = {fmt(q, 3)})"
    )
    if not _close(at_rest, gravity, 1e-6):
        if np.abs(at_rest).max() < 0.05 * np.abs(gravity).max():
            hint = (
                "the command is (almost) zero, so nothing holds the arm up against gravity: "
                "without gravity compensation the arm sags below the goal (4–5 cm in the "
                "closed loop)"
            )
        elif _close(at_rest, -gravity, 1e-6):
            hint = (
                "the gravity term has the wrong sign: it pulls the arm down instead of holding it"
            )
        else:
            hint = "the arm must be held up against gravity (arm.gravity_torques), nothing more"
        raise AssertionError(
            f"{where} the torques should be the gravity torques {fmt(gravity, 3)} N m, got "
            f"{fmt(at_rest, 3)}: {hint}"
        )
    qd = np.array([0.3, -0.2, 0.25, 0.3, -0.3, 0.2, 0.4])
    moving = command(student, q.copy(), qd.copy(), x.copy(), far.copy(), **TORQUE_GAINS)
    change = moving - at_rest
    expected = -TORQUE_GAINS["damping"] * qd
    if not _close(change, expected, 1e-6):
        if np.abs(change).max() < 1e-9:
            hint = (
                "the command does not change with the joint velocities: the damping is missing, "
                "and without it the potential is an undamped spring that keeps the arm swinging"
            )
        elif np.dot(change, qd) > 0:
            hint = (
                "the damping pushes along the motion and feeds energy in: damping must oppose "
                "the velocity"
            )
        else:
            hint = "the damping term must oppose the motion, in proportion to each joint's velocity"
        raise AssertionError(
            f"{where.replace('at rest', 'moving')} with q̇ = {fmt(qd, 2)} rad/s and "
            f"damping = {TORQUE_GAINS['damping']:g}, the torques should change by "
            f"{fmt(expected, 3)} N m from those at rest, got {fmt(change, 3)}: {hint}"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_velocity_controller_point_obstacle(pf):
    """velocity mode: the end effector reaches the goal past a point obstacle without touching it"""
    with _graded_with(pf, *FORCES):
        run, ball = _point_obstacle_run(pf, "velocity", [0.0, 0.0, -0.03])  # reference clears 20 mm
        _check_run(run, "velocity_controller with a ball below the straight line")


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_torque_controller_point_obstacle(pf):
    """torque mode (gravity compensation + damping): goal reached past a point obstacle"""
    with _graded_with(pf, *FORCES):
        _check_torque_terms(pf)
        run, ball = _point_obstacle_run(pf, "torque", [0.0, 0.0, -0.03])  # reference clears 18 mm
        _check_run(run, "torque_controller with a ball below the straight line")
        # the reference moves at most 0.039 rad/s over the last 0.2 s of the 1.5 s run; an undamped
        # arm still 0.38-0.50 rad/s over 1.0-1.5 s (the static check above names it first)
        speed = np.linalg.norm(np.diff(run.q[-200:], axis=0), axis=1).max() / run.dt
        assert speed < 0.15, (
            f"at the goal the arm still moves (joint speed up to {speed:.2f} rad/s in the last "
            "0.2 s): it should come to rest there"
        )


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_point_obstacle_hidden(pf):
    """velocity and torque mode with the ball placed elsewhere"""
    with _graded_with(pf, *FORCES):
        run, _ = _point_obstacle_run(pf, "velocity", [0.04, 0.0, -0.04])  # reference clears 50 mm
        _check_run(run, "velocity_controller with a ball in front of the straight line")
        _check_torque_terms(pf)
        run, _ = _point_obstacle_run(pf, "torque", [0.04, 0.0, -0.04])  # reference clears 43 mm
        _check_run(run, "torque_controller with a ball in front of the straight line")


BOX_GAINS = dict(attractive_gain=30.0, threshold=0.15, repulsive_gain=0.001, influence=0.1)
# the reference is within 59 mm of the target after 0.75 s and stays there (it stops where the
# wall's repulsion balances the attraction, ~49 mm inside the face)
BOX_SECONDS = 1.5


def _box_runs(pf, lower_offset, upper_offset, goal_offsets):
    student = labkit.load_arm("empty")
    x0 = student.fk(student.home)[0]
    lower, upper = x0 + np.array(lower_offset), x0 + np.array(upper_offset)
    for offset in goal_offsets:
        goal = x0 + np.array(offset)
        sim = labkit.load_arm("empty")
        controller = Command(
            pf.box_controller, "box_controller", (7,), (student, Q, goal, lower, upper), BOX_GAINS
        )
        run = closed_loop(
            reactive.simulate, sim, controller, BOX_SECONDS, goal, obstacles=["floor"]
        )
        margin = np.minimum(run.ee - lower, upper - run.ee)
        k = int(np.argmin(margin.min(axis=1)))
        assert margin.min() > 0, (
            f"the end effector left the box {fmt(lower)} … {fmt(upper)} at t = {run.t[k]:.3f} s "
            f"(at {fmt(run.ee[k])}) on its way to {fmt(goal)}"
        )
        target = np.clip(goal, lower, upper)
        miss = np.linalg.norm(run.ee[-1] - target)
        # reference 48.7, 58.8 and 49.1 mm (visible, visible, hidden); an arm that stays where
        # it starts is 150, 173 and 112 mm away
        assert miss < 0.08, (
            f"with the goal {fmt(goal)} the end effector should end near {fmt(target)}, the box point "
            f"closest to the goal, but ended at {fmt(run.ee[-1])} ({miss:.3f} m away)"
        )


@pytest.mark.points(3)
@pytest.mark.time_limit(30)
def test_box_controller(pf):
    """the end effector never leaves the box and ends at the wall nearest to a goal outside"""
    with _graded_with(pf, *FORCES):
        _box_runs(pf, [-0.15, -0.15, -0.15], [0.15, 0.15, 0.1], [[0, 0.25, 0], [0.1, -0.1, 0.2]])


@pytest.mark.points(1)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(20)
def test_box_controller_hidden(pf):
    """box_controller with another box and a goal below it"""
    with _graded_with(pf, *FORCES):
        _box_runs(pf, [-0.1, -0.2, -0.1], [0.2, 0.1, 0.15], [[0.05, 0.0, -0.3]])


WHOLE_GAINS = dict(
    attractive_gain=30.0,
    threshold=0.15,
    repulsive_gain=0.002,
    influence=0.15,
    joint_limit_gain=0.01,
    joint_limit_influence=0.2,
)


TABLE_GAINS = dict(
    attractive_gain=30.0,
    threshold=0.15,
    repulsive_gain=0.0005,
    influence=0.1,
    joint_limit_gain=0.01,
    joint_limit_influence=0.2,
)


def _table_run(
    pf,
    start,
    goal,
    duration=2.5,
    tolerance=0.03,
    scene="table",
    obstacles=(),
    gains=TABLE_GAINS,
    names=("table",),
):
    student = labkit.load_arm(scene, obstacles=list(obstacles))
    sim = labkit.load_arm(scene, obstacles=list(obstacles))
    q0 = reactive.inverse_kinematics(sim, np.array(start))
    goal = np.array(goal, dtype=float)
    names = list(names)
    controller = Command(
        pf.whole_body_controller, "whole_body_controller", (7,), (student, Q, goal, names), gains
    )
    return closed_loop(
        reactive.simulate,
        sim,
        controller,
        duration,
        goal,
        q0=q0,
        obstacles=names,
        tolerance=tolerance,
    )


def _whole_body_parts(arm, q, goal, names, gains) -> dict[str, np.ndarray]:
    """The grader's own terms of the whole-body command (by finite differences of its
    potentials): the attraction, the repulsion of every pair at its own point, the same
    repulsion through the end effector's Jacobian, and the joint-limit term."""
    near = reactive.closest_points(arm, q, names, gains["influence"])
    k, reach = gains["repulsive_gain"], gains["influence"]
    pull = -difference_quotient(
        lambda x: _u_att(x, goal, gains["attractive_gain"], gains["threshold"]), near.ee
    )
    own, at_hand, hand = np.zeros(7), np.zeros(7), np.zeros(7)
    for d, g, jac, geom in zip(
        near.distance, near.gradient, near.jacobian, near.robot_geom, strict=True
    ):
        eps = 1e-6 * max(d, 1e-3)
        push = -(_u_rep(d + eps, k, reach) - _u_rep(d - eps, k, reach)) / (2 * eps) * g
        own += jac.T @ push
        at_hand += near.ee_jacobian.T @ push
        if geom.startswith(("hand", "left_finger", "right_finger")):
            hand += jac.T @ push
    limits = -difference_quotient(
        lambda x: _u_limits(
            x, arm.lower, arm.upper, gains["joint_limit_gain"], gains["joint_limit_influence"]
        ),
        q,
    )
    return dict(
        attraction=near.ee_jacobian.T @ pull,
        own=own,
        at_hand=at_hand,
        hand=hand,
        limits=limits,
        near=near,
    )


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_table_a_to_b(pf):
    """from A to B just above the table without touching it"""
    with _graded_with(pf, *WHOLE_BODY):
        # reference: time to the goal 0.26 s and 1.52 s, clearance 63 mm and 78 mm
        run = _table_run(pf, (0.5, -0.3, 0.34), (0.5, 0.3, 0.34), duration=1.0)
        _check_run(run, "A = (0.5, -0.3, 0.34) to B = (0.5, 0.3, 0.34) above the table")
        run = _table_run(pf, (0.4, 0.25, 0.35), (0.75, -0.2, 0.33), duration=2.0)
        _check_run(run, "A = (0.4, 0.25, 0.35) to B = (0.75, -0.2, 0.33) above the table")


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_whole_body_every_link(pf):
    """whole body: each link's closest point is repelled through its own Jacobian"""
    with _graded_with(pf, *WHOLE_BODY):
        names = ["table", "ball_0"]
        # 1: a ball over the forearm, the hand 15+ cm from everything; 2: the ball over the forearm
        # and the hand just above the table. Joint 7 is 0.1 rad from its upper limit in both.
        for ee, centre in [
            ((0.45, 0.0, 0.55), (0.12, 0.0, 0.86)),
            ((0.45, 0.1, 0.36), (0.15, 0.1, 0.78)),
        ]:
            balls = [labkit.Sphere(centre, 0.05, name="ball_0")]
            grader = labkit.load_arm("table", obstacles=balls)
            student = labkit.load_arm("table", obstacles=balls)
            q = reactive.inverse_kinematics(grader, np.array(ee))
            q[6] = grader.upper[6] - 0.1
            goal = np.array(ee) + np.array([0.0, 0.2, 0.0])
            got = returned_array(
                pf.whole_body_controller(
                    student, q.copy(), goal.copy(), list(names), **WHOLE_GAINS
                ),
                "whole_body_controller",
                (7,),
            )
            parts = _whole_body_parts(grader, q, goal, names, WHOLE_GAINS)
            near = parts.pop("near")
            expected = parts["attraction"] + parts["own"] + parts["limits"]
            # relative error of the reference 2e-10 and 1e-11 (finite differences); an end-effector
            # -only field is off by 1.0-3.7, one without the joint-limit term by 0.45 and 0.0096
            if _close(got, expected, 1e-5):
                continue
            pairs = ", ".join(
                f"{r}–{o} {d * 1000:.0f} mm"
                for r, o, d in zip(near.robot_geom, near.obstacle_geom, near.distance, strict=True)
            )
            where = (
                f"with the ball at {fmt(centre)} over the forearm and the end effector at {fmt(ee)} "
                f"(pairs within Q* = {WHOLE_GAINS['influence']} m: {pairs})"
            )
            attraction, limits = parts["attraction"], parts["limits"]
            if _close(got, attraction + parts["at_hand"] + limits, 1e-5) or _close(
                got, attraction + parts["hand"] + limits, 1e-5
            ):
                hint = (
                    "only the end effector is repelled: the forearm's closest point to the ball must "
                    "be pushed away too, each pair's force acting at its own robot point through that "
                    "point's Jacobian"
                )
            elif _close(got, attraction + parts["own"], 1e-5):
                hint = "the joint-limit term is missing (joint 7 is 0.1 rad from its upper limit)"
            elif _close(got, attraction + limits, 1e-5):
                hint = "no obstacle is repelled at all"
            else:
                hint = (
                    "it is the attraction at the end effector, one repulsion at the robot point of "
                    "every pair that closest_points finds, and the joint-limit term"
                )
            raise AssertionError(
                f"{where} the command should be {fmt(expected)} rad/s, got {fmt(got)}: {hint}"
            )


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(20)
def test_table_goal_inside_table(pf):
    """a goal inside the table: the arm stops above it and never touches it"""
    with _graded_with(pf, *WHOLE_BODY):
        goal = np.array([0.6, 0.0, 0.24])
        # reference: clears the table by 25 mm and ends 3.5 mm (in x, y) from the goal after 1.5 s
        run = _table_run(pf, (0.6, 0.0, 0.45), goal, gains=WHOLE_GAINS, duration=1.5)
        _check_run(run, "a goal inside the table", reach=False)
        miss = np.linalg.norm(run.ee[-1, :2] - goal[:2])
        assert miss < 0.06, (
            f"the end effector should stop above the goal {fmt(goal)}, but ended at {fmt(run.ee[-1])}"
        )


@pytest.mark.points(2)
@pytest.mark.time_limit(30)
def test_whole_body_ball_and_table(pf):
    """whole body: every link keeps clear of a ball and the table on the way from A to B"""
    with _graded_with(pf, *WHOLE_BODY):
        balls = [labkit.Sphere((0.45, 0.0, 0.55), 0.05, name="ball_0")]
        run = _table_run(
            pf,
            (0.45, -0.3, 0.4),
            (0.45, 0.3, 0.4),
            duration=3.0,  # the reference takes 2.81 s to the goal and clears 65 mm
            obstacles=balls,
            gains=WHOLE_GAINS,
            names=("table", "ball_0"),
        )
        _check_run(run, "from (0.45, -0.3, 0.4) to (0.45, 0.3, 0.4) under a ball")


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_whole_body_hidden(pf):
    """whole body with two balls, one at the elbow's height"""
    with _graded_with(pf, *WHOLE_BODY):
        balls = [
            labkit.Sphere((0.2, 0.0, 0.75), 0.06, name="ball_0"),
            labkit.Sphere((0.6, 0.0, 0.45), 0.05, name="ball_1"),
        ]
        run = _table_run(
            pf,
            (0.45, -0.3, 0.4),
            (0.45, 0.3, 0.4),
            duration=3.0,
            obstacles=balls,
            gains=WHOLE_GAINS,
            names=("table", "ball_0", "ball_1"),
            tolerance=0.04,
        )
        _check_run(run, "from (0.45, -0.3, 0.4) to (0.45, 0.3, 0.4) between two balls")


MOVING_HORIZON = 0.2
MOVING = (*WHOLE_BODY, "predicted_distance")


def _ball_path(hold, offset, direction, speed: float = 2.0) -> reactive.SinusoidPath:
    """A ball thrown past ``hold + offset`` along ``direction`` at up to ``speed``: one pass.

    It starts 1 m before the crossing point and crosses it after ~0.5 s; the
    sinusoid's amplitude (2 m) is far beyond the workspace, so it does not come back.
    """
    amplitude = 2.0
    return reactive.SinusoidPath(
        center=np.asarray(hold, dtype=float) + np.asarray(offset, dtype=float),
        amplitude=amplitude * np.asarray(direction, dtype=float),
        period=2 * np.pi * amplitude / speed,
        phase=-np.arcsin(1.0 / amplitude),
    )


def _moving_run(
    pf, hold, offset, direction, horizon: float = MOVING_HORIZON, seconds: float = 3.0
) -> reactive.Run:
    """The arm holds ``hold`` while a ball flies through; the loop enforces the Franka's
    acceleration limits (:data:`labkit.reactive.ACCELERATION_LIMITS`)."""
    hold = np.array(hold, dtype=float)
    path = _ball_path(hold, offset, direction)
    student, sim = labkit.load_arm("moving_obstacle"), labkit.load_arm("moving_obstacle")
    q0 = reactive.inverse_kinematics(sim, hold)
    controller = Command(
        pf.moving_obstacle_controller,
        "moving_obstacle_controller",
        (7,),
        (student, Q, hold, at_time(path.position), at_time(path.velocity)),
        {**WHOLE_GAINS, "horizon": horizon},
    )
    return closed_loop(
        reactive.simulate,
        sim,
        controller,
        seconds,
        hold,
        q0=q0,
        path=path,
        tolerance=0.05,
        obstacles=["moving_obstacle", "table"],
        acceleration_limits=reactive.ACCELERATION_LIMITS,
    )


VISIBLE_BALL = dict(hold=(0.45, 0.0, 0.45), offset=(0.0, 0.0, 0.0), direction=(0.0, 1.0, 0.0))
MOVING_SECONDS = 2.0  # the reference is back within 5 cm of the hold for good after 1.41 s


@pytest.mark.points(3)
@pytest.mark.time_limit(20)
def test_moving_obstacle(pf):
    """a ball thrown at 2 m/s through the end effector: the arm dodges it in time and comes back"""
    with _graded_with(pf, *MOVING):
        run = _moving_run(pf, **VISIBLE_BALL, seconds=MOVING_SECONDS)  # reference clears 168 mm
        _check_run(
            run,
            f"a ball flying through the end effector at 2 m/s (horizon {MOVING_HORIZON} s; "
            "the arm accelerates within the Franka's limits)",
        )


@pytest.mark.points(1)
@pytest.mark.time_limit(20)
def test_moving_obstacle_velocity_matters(pf):
    """the same ball with horizon = 0 (distance only): the arm comes much closer"""
    with _graded_with(pf, *MOVING):
        # the ball passes the hand at ~0.52 s; the blind run's closest approach is at 0.54 s
        ahead = _moving_run(pf, **VISIBLE_BALL, seconds=1.0)
        blind = _moving_run(pf, **VISIBLE_BALL, horizon=0.0, seconds=1.0)
        # reference: blind −28 mm, ahead +168 mm; the threshold asks for 30 mm of the 196 mm
        assert blind.min_clearance < ahead.min_clearance - 0.03, (
            f"with horizon = 0 the field should see the distance only and let the ball come much "
            f"closer than with horizon = {MOVING_HORIZON} s, but the clearances are "
            f"{blind.min_clearance * 1000:.0f} mm and {ahead.min_clearance * 1000:.0f} mm: does "
            "the horizon change the field (the predicted gap in place of the distance, for the "
            "moving obstacle's pairs)?"
        )


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(20)
def test_moving_obstacle_hidden(pf):
    """the ball from the other side, just above another hold position"""
    with _graded_with(pf, *MOVING):
        ball = dict(hold=(0.5, -0.1, 0.42), offset=(0.0, 0.0, 0.02), direction=(0.0, -1.0, 0.0))
        run = _moving_run(pf, **ball, seconds=MOVING_SECONDS)  # reference clears 139 mm
        _check_run(run, "a ball flying from +y past the end effector, 2 cm above it, at 2 m/s")


# ------------------------------------------------- planner + reactive layer
def _grader_progress(waypoints: np.ndarray, q: np.ndarray) -> tuple[float, float, float]:
    """The grader's own progress along a path: (arc length of the path point closest to ``q``,
    the path's length, the distance from ``q`` to that point), segment by segment."""
    closest, progress, walked = math.inf, 0.0, 0.0
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        segment = b - a
        length = float(np.linalg.norm(segment))
        share = float(np.dot(q - a, segment)) / length**2 if length > 0 else 0.0
        share = min(max(share, 0.0), 1.0)
        gap = float(np.linalg.norm(q - a - share * segment))
        if gap < closest - 1e-12:  # the first segment wins a tie
            closest, progress = gap, walked + share * length
        walked += length
    return progress, walked, closest


def _grader_point_at(waypoints: np.ndarray, arc: float) -> np.ndarray:
    """The point of the path at arc length ``arc`` (its end beyond)."""
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        length = float(np.linalg.norm(b - a))
        if arc <= length:
            return a + (arc / length) * (b - a) if length > 0 else a.copy()
        arc -= length
    return waypoints[-1].copy()


def _grader_attractor(waypoints: np.ndarray, q: np.ndarray, lookahead: float) -> np.ndarray:
    progress, total, _ = _grader_progress(waypoints, q)
    return _grader_point_at(waypoints, min(progress + lookahead, total))


def _check_path_attractor(pf) -> None:
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [3.0, 1.0]])
    cases = [  # (path, q, lookahead): what each case checks
        (corner, [0.0, 0.0], 0.5),  # at the start: L along the first segment
        (corner, [0.8, 0.1], 0.5),  # beside the first segment: L carries it round the corner
        (corner, [1.2, 0.5], 0.3),  # beside the second segment
        (corner, [2.0, 0.4], 0.5),  # nearer the third segment than the second
        (corner, [0.4, -0.3], 0.0),  # L = 0: the closest point itself
        (corner, [2.9, 1.2], 0.5),  # near the end: it stops at the goal
    ]
    rng = np.random.default_rng(21)
    path = PLANNED_PATH
    middle = (path[4] + path[5]) / 2
    for q in (path[0], middle + rng.normal(scale=0.05, size=7), path[-2], path[-1] + 0.1):
        cases.append((path, q, 0.3))
    for waypoints, q, lookahead in cases:
        q = np.array(q, dtype=float)
        got = returned_array(
            pf.path_attractor(waypoints.copy(), q.copy(), lookahead), "path_attractor", q.shape
        )
        expected = _grader_attractor(waypoints, q, lookahead)
        if np.abs(got - expected).max() < 1e-7:
            continue
        closest = _grader_attractor(waypoints, q, 0.0)
        if np.allclose(got, closest, atol=1e-7):
            hint = (
                "it is the closest point of the path: the attractor does not run ahead, so the "
                "pull vanishes where the robot stands. Walk lookahead further along the path"
            )
        elif np.allclose(got, waypoints[-1], atol=1e-7):
            hint = (
                "it jumped to the end of the path (the goal): the attractor must stay lookahead "
                "ahead of the robot's progress, or the pull points straight at the goal again, "
                "as the pure field's does"
            )
        elif any(np.allclose(got, w, atol=1e-7) for w in waypoints):
            hint = (
                "it is a waypoint: from the closest point, walk lookahead along the path by arc "
                "length (segments are longer or shorter than lookahead)"
            )
        else:
            hint = (
                "the progress is the arc length of the path point closest to q (project q onto "
                "every segment, t clipped to [0, 1], keep the closest); the attractor lies "
                "lookahead further along the path, at most at its end"
            )
        raise AssertionError(
            f"on the path {fmt(waypoints, 3)} with q = {fmt(q, 3)} and lookahead = {lookahead} "
            f"the attractor should be {fmt(expected)}, got {fmt(got)}: {hint}"
        )


GRADER["path_attractor"] = _grader_attractor
CHECKS["path_attractor"] = _check_path_attractor
PLANNED = (*MOVING, "path_attractor")
PLANNED_GAINS = dict(
    lookahead=0.3,
    attractive_gain=20.0,
    threshold=0.15,
    repulsive_gain=0.002,
    influence=0.15,
    horizon=0.2,
    joint_limit_gain=0.01,
    joint_limit_influence=0.2,
)
PLANNED_GOAL = np.array([0.45, 0.3, 0.4])
# the reference is within the 3 cm tolerance for good after 1.64 s (visible) and 1.74 s (hidden)
PLANNED_SECONDS = 3.0
# The placement of the visible test: a wall across the straight line from A = (0.45, -0.3, 0.4)
# to B = PLANNED_GOAL and two balls (drawn by labkit.reactive.random_crossing, rounded to mm), a
# path planned by the reference RRT-Connect + shortcut in the scene with the obstacles grown by
# 8 cm (labkit.reactive.Crossing.problem; verify_path finds nothing in the real scene), and the
# ball sweeping across the middle of the path (Crossing.sweep), which the planner did not know.
PLANNED_OBSTACLES = (
    labkit.Sphere((0.674, 0.006, 0.789), 0.033, name="ball_0"),
    labkit.Sphere((0.523, -0.062, 0.711), 0.037, name="ball_1"),
    labkit.Box((0.509, 0.04, 0.411), (0.137, 0.02, 0.161), name="wall"),
)
PLANNED_PATH = np.array(
    [
        [-0.2374, -0.1872, -0.2945, -2.1434, -0.2347, 2.1607, 0.7854],
        [-0.2372, -0.1872, -0.2946, -2.1431, -0.2350, 2.1607, 0.7848],
        [-0.2412, -0.2018, -0.2825, -2.0917, -0.2228, 2.1895, 0.6542],
        [-0.2879, -0.3319, -0.1530, -1.7169, -0.0909, 2.4386, -0.2129],
        [-0.3213, -0.3954, -0.0704, -1.6145, -0.0052, 2.5518, -0.3535],
        [-0.2566, -0.3784, 0.0590, -1.5902, 0.0626, 2.4891, -0.3303],
        [-0.1737, -0.3502, 0.1938, -1.5907, 0.1148, 2.4155, -0.2675],
        [-0.1475, -0.3385, 0.2177, -1.6113, 0.1086, 2.4010, -0.2267],
        [-0.0521, -0.2975, 0.2920, -1.6914, 0.0845, 2.3551, -0.0739],
        [0.2604, -0.1800, 0.3414, -2.1115, 0.1692, 2.1828, 0.7120],
        [0.2374, -0.1872, 0.2945, -2.1434, 0.2347, 2.1607, 0.7854],
    ]
)
PLANNED_SWEEP = reactive.SinusoidPath((0.6596, -0.0912, 0.8925), (0.25, 0.0, 0.0), 3.5, 2.705)


def _planned_run(pf, obstacles, waypoints, sweep) -> reactive.Run:
    """The closed loop of the architecture: the submission's planned_controller on the stored
    path, the ball sweeping across it, the Franka's acceleration limits."""
    ball = labkit.Sphere(sweep.position(0.0), 0.05, name="moving_obstacle", moving=True)
    scene = [*obstacles, ball]
    student, sim = labkit.load_arm("table", obstacles=scene), labkit.load_arm("table", scene)
    controller = Command(
        pf.planned_controller,
        "planned_controller",
        (7,),
        (student, Q, waypoints, at_time(sweep.position), at_time(sweep.velocity)),
        PLANNED_GAINS,
    )
    return closed_loop(
        reactive.simulate,
        sim,
        controller,
        PLANNED_SECONDS,
        PLANNED_GOAL,
        q0=waypoints[0],
        path=sweep,
        tolerance=0.03,
        acceleration_limits=reactive.ACCELERATION_LIMITS,
    )


def _check_planned(run: reactive.Run, waypoints: np.ndarray, what: str) -> None:
    """Feedback on a run of the architecture: which layer failed, from where the arm went."""
    if run.min_clearance <= 0:
        k = int(np.argmin(run.clearance))
        robot, obstacle = run.closest[k]
        if obstacle == "moving_obstacle":
            hint = (
                "the planner did not know this ball; the reactive part (moving_obstacle_controller "
                "with attractive_gain=0, added to the pull) must keep the whole arm away from it"
            )
        else:
            hint = (
                "the planned path keeps 8 cm from it, so the arm left the path: the pull acts in "
                "joint space, towards path_attractor's point, and the reactive part repels"
            )
        raise AssertionError(
            f"{what}: the arm touched the {'sweeping ball' if obstacle == 'moving_obstacle' else obstacle} "
            f"at t = {run.t[k]:.3f} s ({robot}, penetration {-run.clearance[k] * 1000:.1f} mm): {hint}"
        )
    if run.reached:
        return
    progress, total, off = _grader_progress(waypoints, run.q[-1])
    where = (
        f"{what}: the end effector did not reach the goal {fmt(run.goal)} within {run.t[-1]:.1f} s; "
        f"it ended {run.goal_error[-1]:.3f} m away (tolerance {run.tolerance} m), "
        f"{progress / total:.0%} along the path and {off:.2f} rad from it"
    )
    # reference: 100 % along, 0.00 rad off. Measured on the wrong answers (visible, hidden): a
    # pull straight at the goal configuration ends 0.50 and 0.47 rad off the path (2 % and 0 %
    # along, stalled in front of the wall); an attractor that never advances 2 % along and
    # 0.01 rad off. The thresholds sit between them
    if off > 0.3:
        hint = (
            "the arm left the planned path and "
            + ("stopped: a local minimum, " if run.stalled else "is stuck, ")
            + "as the pure field's pull straight at the goal is. The pull must be towards "
            "path_attractor's point on the path, in joint space"
        )
    elif progress < 0.1 * total:
        hint = (
            "the arm barely left the start: the pull must be towards a point lookahead ahead of "
            "its progress (path_attractor), or it vanishes where the arm stands"
        )
    else:
        hint = "it stayed near the path: is the pull strong enough to carry it to the end?"
    raise AssertionError(f"{where}: {hint}")


@pytest.mark.points(2)
@pytest.mark.time_limit(10)
def test_path_attractor(pf):
    """path_attractor: the path point lookahead ahead of the robot's progress, stopping at the end"""
    _check_path_attractor(pf)


@pytest.mark.points(3)
@pytest.mark.time_limit(30)
def test_planned_path(pf):
    """planner + reactive layer: past a wall where the pure field stalls, a ball sweeping across"""
    with _graded_with(pf, *PLANNED):
        run = _planned_run(pf, PLANNED_OBSTACLES, PLANNED_PATH, PLANNED_SWEEP)
        # reference: clears everything by 95 mm, at the goal after 1.64 s, 13 mm from it at the end.
        # Measured in the same loop: the pure field ends 394 mm away in front of the wall; the path
        # alone (repulsive_gain = 0) is hit by the sweeping ball, 14 mm deep
        _check_planned(
            run, PLANNED_PATH, "following a planned path past a wall, a ball sweeping across"
        )


PLANNED_HIDDEN_OBSTACLES = (
    labkit.Sphere((0.624, -0.07, 0.666), 0.064, name="ball_0"),
    labkit.Sphere((0.539, 0.024, 0.693), 0.059, name="ball_1"),
    labkit.Box((0.514, 0.025, 0.383), (0.088, 0.02, 0.133), name="wall"),
)
PLANNED_HIDDEN_PATH = np.array(
    [
        [-0.2374, -0.1872, -0.2945, -2.1434, -0.2347, 2.1607, 0.7854],
        [-0.2254, -0.1930, -0.2996, -2.1168, -0.2553, 2.1633, 0.7366],
        [-0.2557, -0.2573, -0.2010, -1.8532, -0.0583, 2.3598, -0.0785],
        [-0.2913, -0.2743, -0.1288, -1.7261, 0.0100, 2.4451, -0.2779],
        [-0.3015, -0.2746, -0.1116, -1.7039, 0.0170, 2.4583, -0.2769],
        [-0.2379, -0.3372, 0.1703, -1.4747, 0.1923, 2.5033, -0.3204],
        [-0.1563, -0.3217, 0.2482, -1.5293, 0.2025, 2.4273, -0.2331],
        [-0.1442, -0.3172, 0.2569, -1.5440, 0.1999, 2.4171, -0.2118],
        [0.0936, -0.2305, 0.4108, -1.8352, 0.1461, 2.2348, 0.2136],
        [0.1836, -0.1979, 0.4621, -1.9460, 0.1244, 2.1726, 0.3781],
        [0.2445, -0.1800, 0.4393, -2.0227, 0.1012, 2.1873, 0.5127],
        [0.2457, -0.1846, 0.3115, -2.1318, 0.2109, 2.1687, 0.7587],
        [0.2374, -0.1872, 0.2945, -2.1434, 0.2347, 2.1607, 0.7854],
    ]
)
PLANNED_HIDDEN_SWEEP = reactive.SinusoidPath(
    (0.6749, -0.0254, 0.9164), (0.25, 0.0, 0.0), 3.5, 4.064
)


@pytest.mark.points(2)
@pytest.mark.visibility("hidden")
@pytest.mark.time_limit(30)
def test_planned_path_hidden(pf):
    """planner + reactive layer with another wall, other balls and another sweep"""
    with _graded_with(pf, *PLANNED):
        run = _planned_run(pf, PLANNED_HIDDEN_OBSTACLES, PLANNED_HIDDEN_PATH, PLANNED_HIDDEN_SWEEP)
        # reference (another random_crossing): clears everything by 62 mm, at the goal after 1.74 s,
        # 6 mm from it at the end; the pure field ends 419 mm away, the path alone is hit 11 mm deep
        _check_planned(run, PLANNED_HIDDEN_PATH, "a planned path past another wall and sweep")

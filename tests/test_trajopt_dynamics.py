"""The Franka's symbolic inverse dynamics (labkit.trajopt.dynamics) against MuJoCo.

The reference is ``arm.inverse_dynamics`` (``mj_inverse`` with constraints off, the
computation the grader runs); finite differences of it for the CasADi Jacobians.
"""

from __future__ import annotations

import casadi as ca
import mujoco
import numpy as np
import pytest

import labkit
from labkit.trajopt.dynamics import FUNCTIONS, SymbolicDynamics
from labkit.trajopt.links import Links
from labkit.trajopt.problem import finite_differences

#: measured max |τ − mj_inverse| 1.4e-13 N·m over the 60 samples per scene (and over 200),
#: on torques up to ~100 N·m: the reference passes with a margin of ~7000; the wrong models
#: of test_a_wrong_model_is_caught are off by 1.3e-3 to 110 N·m
TOLERANCE = 1e-9


def samples(arm, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``count`` random (q, q̇, q̈): q within the limits, |q̇| up to the velocity limits,
    |q̈| up to 10 rad/s²."""
    rng = np.random.default_rng(seed)
    return [
        (
            arm.random_configuration(rng),
            rng.uniform(-1.0, 1.0, 7) * arm.velocity_limits,
            rng.uniform(-10.0, 10.0, 7),
        )
        for _ in range(count)
    ]


def largest_error(dynamics: SymbolicDynamics, arm, knots) -> float:
    """Max |τ_symbolic − τ_MuJoCo| over ``knots``, in one batch call."""
    qs, qds, qdds = (np.array(a) for a in zip(*knots, strict=True))
    reference = arm.inverse_dynamics_batch(qs, qds, qdds)
    return float(np.abs(dynamics.torques(qs, qds, qdds) - reference).max())


@pytest.fixture(scope="module", params=["table", "shelf"])
def scene(request):
    arm = labkit.load_arm(request.param)
    return arm, SymbolicDynamics.from_arm(arm)


@pytest.fixture(scope="module")
def table():
    arm = labkit.load_arm("table")
    return arm, SymbolicDynamics.from_arm(arm)


def test_function_names_are_the_attributes(table):
    _, dynamics = table
    for name in FUNCTIONS:
        function = dynamics.function(name)
        assert isinstance(function, ca.Function) and function.name() == name
        assert function.size1_in(0) == 7


def test_inverse_dynamics_is_mj_inverse(scene):
    arm, dynamics = scene
    knots = samples(arm, 60, seed=1)
    assert largest_error(dynamics, arm, knots) <= TOLERANCE
    # one knot through the Function itself, and through torques' single-knot form
    q, qd, qdd = knots[0]
    reference = arm.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(
        np.asarray(dynamics.inverse_dynamics(q, qd, qdd)).ravel(), reference, rtol=0, atol=TOLERANCE
    )
    np.testing.assert_allclose(dynamics.torques(q, qd, qdd), reference, rtol=0, atol=TOLERANCE)


def test_obstacles_do_not_change_the_dynamics(table):
    arm, dynamics = table
    shelf = SymbolicDynamics.from_arm(labkit.load_arm("shelf"))
    qs, qds, qdds = (np.array(a) for a in zip(*samples(arm, 20, seed=2), strict=True))
    # only the links enter (measured: the same numbers to the last bit)
    np.testing.assert_allclose(
        shelf.torques(qs, qds, qdds), dynamics.torques(qs, qds, qdds), rtol=0, atol=TOLERANCE
    )


def test_gravity_and_mass_matrix_are_mujocos(table):
    arm, dynamics = table
    for q, _, _ in samples(arm, 10, seed=3):
        # measured 2.1e-14 N·m (gravity) and 1.6e-15 kg·m² (M, armature on the diagonal)
        np.testing.assert_allclose(
            np.asarray(dynamics.gravity(q)).ravel(), arm.gravity_torques(q), rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(
            np.asarray(dynamics.mass_matrix(q)), arm.mass_matrix(q), rtol=0, atol=1e-9
        )


def variant(change) -> SymbolicDynamics:
    """The dynamics built from a table arm whose model (or state) ``change`` edits."""
    arm = labkit.load_arm("table")
    change(arm)
    return SymbolicDynamics.from_arm(arm)


def _flip_gravity(arm):
    arm.model.opt.gravity[:] *= -1


def _drop_armature(arm):
    arm.model.dof_armature[:] = 0.0


def _drop_damping(arm):
    arm.model.dof_damping[:] = 0.0


def _close_fingers(arm):
    arm.data.qpos[7:9] = 0.0  # home has them open at 0.04 m


@pytest.mark.parametrize(
    ("change", "smallest"),
    [
        # measured errors over the 30 knots: 110, 1.0, 2.6 and 1.3e-3 N·m
        (_flip_gravity, 50.0),
        (_drop_armature, 0.5),
        (_drop_damping, 1.0),
        (_close_fingers, 5e-4),
    ],
    ids=["gravity-flipped", "no-armature", "no-damping", "fingers-closed"],
)
def test_a_wrong_model_is_caught(table, change, smallest):
    arm, _ = table
    error = largest_error(variant(change), arm, samples(arm, 30, seed=4))
    assert error > smallest  # and so far above TOLERANCE: the agreement test would fail
    assert error > 1e5 * TOLERANCE


def test_springs_and_disable_flags_follow_the_model():
    """Springs (absent from the Franka) and a disabled gravity, in both MuJoCo and here."""
    arm = labkit.load_arm("table")
    arm.model.jnt_stiffness[:7] = np.linspace(1.0, 7.0, 7)
    arm.model.qpos_spring[:7] = 0.3
    arm.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)
    dynamics = SymbolicDynamics.from_arm(arm)
    assert not dynamics.links.gravity.any() and dynamics.links.stiffness[6] == 7.0
    # measured 7.8e-14 N·m
    assert largest_error(dynamics, arm, samples(arm, 10, seed=5)) <= TOLERANCE


def test_unsupported_model_features_are_refused():
    arm = labkit.load_arm("table")
    arm.model.body_gravcomp[arm.model.body("link3").id] = 1.0
    with pytest.raises(ValueError, match="body_gravcomp"):
        SymbolicDynamics.from_arm(arm)


def test_jacobians_match_finite_differences_of_mujoco(table):
    arm, dynamics = table
    step = 1e-6
    for q, qd, qdd in samples(arm, 4, seed=6):
        dq, dqd, dqdd = (np.asarray(m) for m in dynamics.jacobian(q, qd, qdd))
        eye = np.eye(7)
        fd_q = np.column_stack(
            [
                arm.inverse_dynamics(q + step * e, qd, qdd)
                - arm.inverse_dynamics(q - step * e, qd, qdd)
                for e in eye
            ]
        ) / (2 * step)
        fd_qd = np.column_stack(
            [
                arm.inverse_dynamics(q, qd + step * e, qdd)
                - arm.inverse_dynamics(q, qd - step * e, qdd)
                for e in eye
            ]
        ) / (2 * step)
        # central differences: measured 2.8e-8 off (entries up to 39 N·m/rad); the
        # gravity-flipped model's ∂τ/∂q is 77 N·m/rad off
        np.testing.assert_allclose(dq, fd_q, rtol=0, atol=1e-5)
        np.testing.assert_allclose(dqd, fd_qd, rtol=0, atol=1e-5)
        np.testing.assert_allclose(dqdd, arm.mass_matrix(q), rtol=0, atol=1e-9)


def test_trajectory_torques_follow_the_problems_discrete_model(table):
    """At rest before and after (the grader's model, labkit.trajopt.problem), and the
    interior-only variant, both equal to mj_inverse of the same differences."""
    arm, dynamics = table
    rng = np.random.default_rng(7)
    dt, count = 0.05, 12
    times = np.arange(count) * dt
    path = arm.home + np.outer(np.sin(2.0 * times), rng.uniform(-0.5, 0.5, 7))  # (T, 7)
    tau = np.asarray(dynamics.trajectory_torques(path.T, dt))
    assert tau.shape == (7, count)
    reference = arm.inverse_dynamics_batch(path, *finite_differences(path, dt))
    np.testing.assert_allclose(tau.T, reference, rtol=0, atol=TOLERANCE)

    inner = np.asarray(dynamics.trajectory_torques(path.T, dt, rest=False))
    assert inner.shape == (7, count - 2)
    np.testing.assert_allclose(inner, tau[:, 1:-1], rtol=0, atol=TOLERANCE)

    # symbolic knots and a symbolic time step (a free final time) give an expression
    knots, step = ca.MX.sym("X", 7, count), ca.MX.sym("dt")
    expression = dynamics.trajectory_torques(knots, step)
    assert expression.shape == (7, count)
    value = ca.Function("tau", [knots, step], [expression])(path.T, dt)
    np.testing.assert_allclose(np.asarray(value), tau, rtol=0, atol=1e-12)


def test_ipopt_keeps_mujocos_torques_within_the_bounds(table):
    """The use in notebook 03: minimum-acceleration motion under torque bounds that the
    unconstrained motion breaks; mj_inverse of the solution stays within them."""
    arm, dynamics = table
    count, dt = 16, 0.04
    start, goal = arm.home, arm.home + np.array([0.8, 0.5, 0.0, 0.4, 0.0, 0.0, 0.0])
    opti = ca.Opti()
    knots = opti.variable(7, count)
    opti.subject_to(knots[:, 0] == start)
    opti.subject_to(knots[:, -1] == goal)
    # at rest before and after, as trajectory_torques pads
    padded = ca.horzcat(knots[:, 0], knots, knots[:, -1])
    acceleration = (padded[:, 2:] - 2 * padded[:, 1:-1] + padded[:, :-2]) / dt**2
    opti.minimize(ca.sumsqr(acceleration) * dt)
    opti.set_initial(knots, np.linspace(start, goal, count).T)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    tau = dynamics.trajectory_torques(knots, dt)
    free = np.abs(opti.solve().value(tau)).max(axis=1)
    # 80 % of the free motion's peaks, but above the gravity torques along the way
    gravity = np.abs([arm.gravity_torques(q) for q in np.linspace(start, goal, 20)]).max(axis=0)
    bound = np.maximum(0.8 * free, 1.3 * gravity)
    assert (free > bound).any()
    opti.subject_to(opti.bounded(-bound[:, None], tau, bound[:, None]))
    path = opti.solve().value(knots).T  # 18 iterations (measured)
    peak = np.abs(arm.inverse_dynamics_batch(path, *finite_differences(path, dt))).max(axis=0)
    # IPOPT's constraint tolerance: measured at most 3.2e-9 relative above a bound
    assert (peak <= bound * (1 + 1e-6)).all()
    # the bounds shape the motion: measured 5 joints at theirs, 4 of them within 2e-8
    assert (peak >= bound * (1 - 1e-6)).sum() >= 3


def test_mapped_functions_put_knots_side_by_side(table):
    arm, dynamics = table
    qs, qds, qdds = (np.array(a) for a in zip(*samples(arm, 3, seed=8), strict=True))
    masses = np.asarray(dynamics.mapped("mass_matrix", 3)(qs.T))
    assert masses.shape == (7, 21)
    np.testing.assert_allclose(masses[:, 7:14], arm.mass_matrix(qs[1]), rtol=0, atol=1e-9)
    assert dynamics.mapped("inverse_dynamics", 3) is dynamics.mapped("inverse_dynamics", 3)


def test_links_lump_the_hand_and_fingers_into_link7(table):
    arm, dynamics = table
    links = dynamics.links
    assert isinstance(links, Links)
    assert links.names == tuple(f"link{k}" for k in range(1, 8))
    assert links.members[6] == ("link7", "hand", "left_finger", "right_finger")
    model = arm.model
    heavy = ["link7", "hand", "left_finger", "right_finger"]
    assert links.mass[6] == pytest.approx(sum(model.body(b).mass[0] for b in heavy))
    # the lumped inertia is a rigid body's: symmetric positive definite
    inertia = links.inertia[6]
    np.testing.assert_allclose(inertia, inertia.T, atol=1e-15)
    assert np.linalg.eigvalsh(inertia).min() > 0


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda d: d.torques(np.zeros(6), np.zeros(7), np.zeros(7)), r"shape \(7,\)"),
        (lambda d: d.torques(np.zeros(7), [np.nan] * 7, np.zeros(7)), "qd must be finite"),
        (lambda d: d.torques(np.zeros((3, 7)), np.zeros((2, 7)), np.zeros((3, 7))), "same shape"),
        (lambda d: d.torques(np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 6))), r"\(N, 7\)"),
        (lambda d: d.torques(np.zeros((0, 7)), np.zeros((0, 7)), np.zeros((0, 7))), "at least"),
        (lambda d: d.trajectory_torques(np.zeros((6, 5)), 0.1), r"\(7, T\)"),
        (lambda d: d.trajectory_torques(np.zeros((7, 1)), 0.1), "T >= 2"),
        (lambda d: d.trajectory_torques(np.zeros((7, 2)), 0.1, rest=False), "T >= 3"),
        (lambda d: d.trajectory_torques(np.zeros((7, 5)), 0.0), "dt must be a positive"),
        (lambda d: d.trajectory_torques(np.full((7, 5), np.inf), 0.1), "finite"),
        (lambda d: d.mapped("inverse_dynamics", 0), r"count \(knots\) must be a whole number >= 1"),
        (lambda d: d.function("forward_dynamics"), "valid names: inverse_dynamics"),
    ],
    ids=[
        "short-q",
        "nan-qd",
        "mismatched",
        "batch-width",
        "empty",
        "rows",
        "knots",
        "interior-knots",
        "dt",
        "inf",
        "count",
        "name",
    ],
)
def test_bad_input_is_a_clear_value_error(table, call, message):
    _, dynamics = table
    with pytest.raises(ValueError, match=message):
        call(dynamics)


def test_from_arm_wants_an_arm():
    with pytest.raises(ValueError, match="FrankaArm"):
        SymbolicDynamics.from_arm(labkit.load_quadruped())

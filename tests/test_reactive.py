"""labkit.reactive: proximity queries, the obstacle path, the closed loop and its metrics."""

from __future__ import annotations

import numpy as np
import pytest

import labkit
from labkit import reactive


@pytest.fixture(scope="module")
def arm():
    balls = [
        labkit.Sphere((0.45, 0.0, 0.55), 0.05, name="ball"),
        labkit.Box((0.5, 0.3, 0.5), (0.05, 0.05, 0.1), name="crate"),
    ]
    return labkit.load_arm("table", obstacles=balls)


def _configurations(arm, count, seed):
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        q = arm.random_configuration(rng)
        if not arm.in_collision(q):
            found.append(q)
    return found


def test_closest_points_match_geom_distance(arm):
    influence = 0.3
    for q in _configurations(arm, 5, seed=0):
        near = reactive.closest_points(arm, q, influence=influence)
        reference = {
            (d.robot_geom, d.obstacle_geom): d
            for d in arm.distances(
                q,
                robot_geoms=reactive.robot_link_geoms(arm),
                obstacles=["table", "ball", "crate"] + [f"table_leg_{i}" for i in range(4)],
                distmax=influence,
            )
            if d.distance < influence
        }
        assert set(zip(near.robot_geom, near.obstacle_geom, strict=True)) == set(reference)
        for i, key in enumerate(zip(near.robot_geom, near.obstacle_geom, strict=True)):
            expected = reference[key]
            assert near.distance[i] == pytest.approx(expected.distance, abs=1e-9)
            assert np.allclose(near.robot_point[i], expected.robot_point, atol=1e-9)
            # the gradient points from the obstacle to the robot: minus GeomDistance.normal
            assert np.allclose(near.gradient[i], -expected.normal, atol=1e-9)
            jac = arm.point_jacobian(q, near.robot_body[i], near.robot_point[i])
            assert np.allclose(near.jacobian[i], jac, atol=1e-10)
        position, _ = arm.fk(q)
        assert np.allclose(near.ee, position) and np.allclose(near.ee_jacobian, arm.jacobian(q)[:3])


def test_closest_points_gradient_is_the_distance_gradient(arm):
    q = arm.home.copy()
    # a ball: its closest points are unique (a capsule parallel to the table's face has many)
    near = reactive.closest_points(arm, q, obstacles=["ball"], influence=0.5)
    assert len(near) > 0
    i = int(np.argmin(near.distance))
    # moving the joints along J^T ∇D increases D at first order
    direction = near.jacobian[i].T @ near.gradient[i]
    eps = 1e-5
    ahead = reactive.closest_points(arm, q + eps * direction, ["ball"], 0.5)
    j = ahead.robot_geom.index(near.robot_geom[i])
    rate = (ahead.distance[j] - near.distance[i]) / eps
    assert rate == pytest.approx(direction @ direction, rel=1e-3)


def test_closest_points_selection_and_errors(arm):
    q = arm.home
    near = reactive.closest_points(
        arm, q, obstacles="table", influence=1.0, robot_geoms=["hand_c0"]
    )
    assert near.robot_geom == ("hand_c0",) and near.obstacle_geom == ("table",)
    assert reactive.closest_points(arm, q, influence=1e-4).distance.shape == (0,)
    with pytest.raises(ValueError, match="valid names"):
        reactive.closest_points(arm, q, obstacles=["chair"])
    with pytest.raises(ValueError, match="influence"):
        reactive.closest_points(arm, q, influence=-1)
    with pytest.raises(ValueError, match="shape"):
        reactive.closest_points(arm, q[:3])


def test_closest_points_sees_the_moving_obstacle_and_leaves_data_alone():
    arm = labkit.load_arm("moving_obstacle")
    before = arm.data.qpos.copy()
    x, _ = arm.fk(arm.home)
    arm.set_obstacle_position("moving_obstacle", x + np.array([0.0, 0.0, -0.2]))
    near = reactive.closest_points(arm, arm.home, obstacles=["moving_obstacle"], influence=0.3)
    assert len(near) > 0 and near.distance.min() < 0.2
    assert np.array_equal(arm.data.qpos, before)


def test_clearance_monitor_matches_min_distance(arm):
    monitor = reactive.ClearanceMonitor(arm, ["ball", "crate", "table"], distmax=0.5)
    for q in _configurations(arm, 4, seed=1):
        arm.set_q(q)
        expected = arm.min_distance(q, obstacles=["ball", "crate", "table"], distmax=0.5).distance
        assert monitor(arm.data) == pytest.approx(min(expected, 0.5), abs=1e-9)
    with pytest.raises(ValueError, match="valid names"):
        reactive.ClearanceMonitor(arm, ["sofa"])


def test_sinusoid_path_velocity_is_the_derivative():
    path = reactive.SinusoidPath((0.5, 0.0, 0.5), (0.0, 0.3, 0.1), period=2.0, phase=0.4)
    for t in (0.0, 0.3, 1.7):
        numeric = (path.position(t + 1e-6) - path.position(t - 1e-6)) / 2e-6
        assert np.allclose(path.velocity(t), numeric, atol=1e-6)
    with pytest.raises(ValueError, match="period"):
        reactive.SinusoidPath((0, 0, 0), (0, 0, 1), period=0)
    with pytest.raises(ValueError, match="center"):
        reactive.SinusoidPath((0, 0), (0, 0, 1), period=1)


def test_inverse_kinematics_reaches_a_point():
    arm = labkit.load_arm("empty")
    target = np.array([0.5, 0.2, 0.4])
    q = reactive.inverse_kinematics(arm, target)
    assert np.linalg.norm(arm.fk(q)[0] - target) < 1e-5 and arm.within_limits(q)


def test_simulate_velocity_mode_and_metrics():
    arm = labkit.load_arm("table")
    goal = arm.fk(arm.home)[0] + np.array([0.0, 0.1, 0.0])
    student = labkit.load_arm("table")

    def controller(t, q, qd):
        x = student.fk(q)[0]
        return student.jacobian(q)[:3].T @ (20.0 * (goal - x))

    commands = []
    run = reactive.simulate(
        arm, controller, 1.0, goal, obstacles=["table"], on_step=lambda t, u: commands.append(u)
    )
    assert len(commands) == 1000 and run.q.shape == (1001, 7) and run.t[-1] == pytest.approx(1.0)
    assert run.reached and run.time_to_goal < 1.0 and not run.stalled
    assert run.min_clearance > 0.1
    assert set(run.summary()) == {
        "reached",
        "time_to_goal",
        "final_error",
        "min_clearance",
        "stalled",
    }


def test_simulate_acceleration_limits_ramp_the_velocity():
    cmd = np.array([1.0, 0, 0, 0, 0, 0, 0])
    moved = {}
    for name, limits in [("ideal", None), ("franka", reactive.ACCELERATION_LIMITS)]:
        arm = labkit.load_arm("empty")
        goal = arm.fk(arm.home)[0]
        run = reactive.simulate(
            arm, lambda t, q, qd: cmd, 0.1, goal, obstacles=["floor"], acceleration_limits=limits
        )
        moved[name] = run.q[-1, 0] - run.q[0, 0]
        speed = np.diff(run.q[:, 0]) / run.dt
    # joint 1 reaches 1 rad/s after 1/15 s: 1/30 rad behind the ideal velocity source
    assert moved["ideal"] == pytest.approx(0.1, abs=3e-3)
    assert moved["franka"] == pytest.approx(0.1 - 1 / 30, abs=3e-3)
    assert speed[10] < 0.25 and speed[-1] == pytest.approx(1.0, abs=0.03)
    arm = labkit.load_arm("empty", actuation="torque")
    with pytest.raises(ValueError, match="velocity"):
        reactive.simulate(
            arm, lambda t, q, qd: np.zeros(7), 0.1, goal, mode="torque", acceleration_limits=10.0
        )
    with pytest.raises(ValueError, match="positive"):
        reactive.simulate(
            labkit.load_arm("empty"), lambda t, q, qd: cmd, 0.1, goal, acceleration_limits=-1.0
        )


def test_simulate_detects_a_stall_and_checks_its_inputs():
    arm = labkit.load_arm("empty")
    far = np.array([0.8, 0.0, 0.3])
    run = reactive.simulate(arm, lambda t, q, qd: np.zeros(7), 1.0, far, obstacles=["floor"])
    assert not run.reached and run.stalled and np.isnan(run.time_to_goal)
    with pytest.raises(ValueError, match="actuation='torque'"):
        reactive.simulate(arm, lambda t, q, qd: np.zeros(7), 0.1, far, mode="torque")
    with pytest.raises(ValueError, match="valid modes"):
        reactive.simulate(arm, lambda t, q, qd: np.zeros(7), 0.1, far, mode="force")
    with pytest.raises(ValueError, match="goal"):
        reactive.simulate(arm, lambda t, q, qd: np.zeros(7), 0.1, [1, 2])
    with pytest.raises(ValueError, match=r"\(7,\) command"):
        reactive.simulate(arm, lambda t, q, qd: np.zeros(3), 0.1, far, obstacles=["floor"])
    with pytest.raises(ValueError, match="moving"):
        path = reactive.SinusoidPath((0, 0, 1), (0, 0, 0.1), 1.0)
        reactive.simulate(arm, lambda t, q, qd: np.zeros(7), 0.1, far, path=path)


def test_simulate_torque_mode_moves_the_mocap_obstacle():
    arm = labkit.load_arm("moving_obstacle", actuation="torque")
    path = reactive.SinusoidPath((0.5, 0.35, 0.55), (0.0, 0.1, 0.0), period=1.0)
    hold = labkit.load_arm("moving_obstacle", actuation="torque")
    run = reactive.simulate(
        arm,
        lambda t, q, qd: hold.gravity_torques(q) - 5.0 * qd,
        0.5,
        arm.fk(arm.home)[0],
        mode="torque",
        path=path,
        record_every=10,
    )
    assert run.obstacle.shape == (51, 3) and np.allclose(run.obstacle[0], path.position(0.0))
    assert run.reached  # gravity compensation holds the arm where it started


def test_detect_stall():
    still = np.zeros((600, 3))
    moving = np.linspace([0, 0, 0], [0.5, 0, 0], 600)
    assert reactive.detect_stall(still, 0.001)
    assert not reactive.detect_stall(moving, 0.001)
    assert not reactive.detect_stall(still[:100], 0.001)  # shorter than the window


def test_the_floor_counts_when_named():
    arm = labkit.load_arm("empty")
    q = arm.home.copy()
    q[1], q[3] = 1.2, -0.5  # reach down towards the floor
    expected = arm.min_distance(q, obstacles=["floor"], distmax=1.0).distance
    near = reactive.closest_points(arm, q, obstacles=["floor"], influence=1.0)
    assert near.distance.min() == pytest.approx(expected, abs=1e-9)
    arm.set_q(q)
    assert reactive.ClearanceMonitor(arm, ["floor"], distmax=1.0)(arm.data) == pytest.approx(
        expected, abs=1e-9
    )

"""The Franka model against the published kinematics, and the FrankaArm API."""

import mujoco
import numpy as np
import pytest

import labkit
from labkit.robots.scenes import SCENES

# Published modified Denavit-Hartenberg rows (a_{i-1}, d_i, alpha_{i-1}) of the Panda.
DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
]


def _rot_x(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rot_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _trans(x, y, z):
    t = np.eye(4)
    t[:3, 3] = x, y, z
    return t


def published_frames(q):
    """Frames of link1..link7, hand and TCP from the published parameters."""
    frames, t = [], np.eye(4)
    for (a, d, alpha), theta in zip(DH, q, strict=True):
        t = t @ _rot_x(alpha) @ _trans(a, 0, 0) @ _rot_z(theta) @ _trans(0, 0, d)
        frames.append(t)
    hand = t @ _trans(0, 0, 0.107) @ _rot_z(-np.pi / 4)
    tcp = hand @ _trans(0, 0, 0.1034)
    return frames + [hand, tcp]


@pytest.fixture(scope="module")
def arm():
    return labkit.load_arm("empty")


def test_every_link_frame_matches_published_kinematics(arm):
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = arm.random_configuration(rng)
        expected = published_frames(q)
        for name, frame in zip(labkit.robots.arm.LINK_NAMES, expected[:-1], strict=True):
            pos, rot = arm.body_pose(q, name)
            assert np.linalg.norm(pos - frame[:3, 3]) < 1e-3, name
            assert np.allclose(rot, frame[:3, :3], atol=1e-6), name
        pos, rot = arm.fk(q)
        assert np.linalg.norm(pos - expected[-1][:3, 3]) < 1e-3
        assert np.allclose(rot, expected[-1][:3, :3], atol=1e-6)


def test_limits_match_the_real_robot(arm):
    lower = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
    upper = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
    np.testing.assert_allclose(arm.lower, lower)
    np.testing.assert_allclose(arm.upper, upper)
    np.testing.assert_allclose(arm.torque_limits, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(arm.velocity_limits, [2.175] * 4 + [2.61] * 3)


def test_published_masses(arm):
    masses = [arm.model.body(name).mass[0] for name in labkit.robots.arm.LINK_NAMES]
    np.testing.assert_allclose(
        masses, [4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522, 0.73]
    )


def test_jacobian_matches_finite_differences(arm):
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = arm.random_configuration(rng)
        jac = arm.jacobian(q)
        pos0, rot0 = arm.fk(q)
        eps = 1e-6
        for j in range(7):
            dq = np.zeros(7)
            dq[j] = eps
            pos1, rot1 = arm.fk(q + dq)
            np.testing.assert_allclose(jac[:3, j], (pos1 - pos0) / eps, atol=1e-5)
            # angular velocity from the skew part of dR R^T
            omega = (rot1 @ rot0.T - np.eye(3)) / eps
            np.testing.assert_allclose(
                jac[3:, j], [omega[2, 1], omega[0, 2], omega[1, 0]], atol=1e-5
            )


def test_home_is_collision_free_and_queries_leave_the_simulation_alone(arm):
    qpos_before = arm.data.qpos.copy()
    assert not arm.in_collision(arm.home)
    arm.fk(np.zeros(7))
    arm.in_collision_batch(np.zeros((3, 7)))
    np.testing.assert_array_equal(arm.data.qpos, qpos_before)


def test_collisions_with_the_table_and_self():
    arm = labkit.load_arm("table")
    q_down = arm.home.copy()
    q_down[1] = 1.2  # shoulder forward: the hand goes through the table top
    assert arm.in_collision(q_down)
    assert any("table" in pair for contact in arm.contacts(q_down) for pair in contact[:2])
    q_self = np.array(
        [-0.29, 1.04, -1.56, -2.92, -0.55, 0.73, -2.37]
    )  # elbow folded: hand at the shoulder
    assert {"link2"} <= {
        name.split("_")[0] for contact in arm.contacts(q_self) for name in contact[:2]
    }
    flags = arm.in_collision_batch(np.stack([arm.home, q_down]))
    assert flags.tolist() == [False, True]
    assert not arm.edge_free(arm.home, q_down, resolution=0.01)
    assert arm.edge_free(arm.home, arm.home + 0.05, resolution=0.01)


def test_batch_agrees_with_single_checks():
    arm = labkit.load_arm("table_clutter")
    rng = np.random.default_rng(2)
    qs = rng.uniform(arm.lower, arm.upper, size=(300, 7))
    batch = arm.in_collision_batch(qs)
    assert batch.tolist() == [arm.in_collision(q) for q in qs]
    assert 0 < batch.mean() < 1


def test_distances_agree_with_geometry():
    sphere = labkit.Sphere(pos=[0.6, 0.0, 0.5], radius=0.05, name="ball")
    arm = labkit.load_arm("empty", obstacles=[sphere])
    q = arm.home
    nearest = arm.min_distance(q)
    assert nearest.obstacle_geom == "ball"
    # the witness point on the ball lies on its surface, and the gap is the distance
    assert abs(np.linalg.norm(nearest.obstacle_point - [0.6, 0, 0.5]) - 0.05) < 1e-6
    assert (
        abs(np.linalg.norm(nearest.obstacle_point - nearest.robot_point) - nearest.distance) < 1e-6
    )
    # brute force over all robot geoms agrees on the minimum
    all_pairs = arm.distances(q, obstacles=["ball"])
    assert min(d.distance for d in all_pairs) == nearest.distance
    # moving the arm towards the ball reduces the distance
    q2 = q.copy()
    q2[1] += 0.3
    assert arm.min_distance(q2).distance < nearest.distance


def test_point_jacobian_at_the_ee_matches_site_jacobian(arm):
    q = arm.home
    pos, _ = arm.fk(q)
    np.testing.assert_allclose(arm.point_jacobian(q, "hand", pos), arm.jacobian(q)[:3], atol=1e-12)


def test_gravity_torques_hold_the_torque_arm_still():
    arm = labkit.load_arm("empty", actuation="torque")
    q0 = arm.home
    arm.set_q(q0)
    for _ in range(1000):
        arm.data.ctrl[:7] = arm.gravity_torques(arm.q)
        mujoco.mj_step(arm.model, arm.data)
    assert np.max(np.abs(arm.q - q0)) < 1e-3


def test_position_servos_reach_a_target():
    arm = labkit.load_arm("empty")
    target = arm.home + np.array([0.3, 0.2, -0.2, 0.3, 0.2, -0.3, 0.2])
    arm.data.ctrl[:7] = target
    for _ in range(3000):
        mujoco.mj_step(arm.model, arm.data)
    assert np.max(np.abs(arm.q - target)) < 0.02


@pytest.mark.parametrize(
    "bad, message",
    [
        ([0.0] * 6, "shape (7,)"),
        ([0.0] * 6 + [np.nan], "finite"),
        ("home", "7 numbers"),
    ],
)
def test_bad_configurations_are_explained(arm, bad, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        arm.fk(bad)


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(ValueError, match="valid scenes: empty, table"):
        labkit.load_arm("tabel")
    with pytest.raises(ValueError, match="valid: position, torque"):
        labkit.load_arm(actuation="velocity")
    arm = labkit.load_arm("table")
    with pytest.raises(ValueError, match="valid names: floor, table"):
        arm.distances(arm.home, obstacles=["tabel"])
    with pytest.raises(ValueError, match="valid bodies: world, link0"):
        arm.body_pose(arm.home, "link8")


@pytest.mark.parametrize("scene", SCENES["franka"])
def test_every_scene_loads_with_home_collision_free(scene):
    arm = labkit.load_arm(scene)
    assert not arm.in_collision(arm.home), arm.contacts(arm.home)


def test_obstacles_from_python():
    obstacles = [
        labkit.Box(pos=[0.5, 0.3, 0.3], size=[0.05, 0.05, 0.05], name="crate"),
        labkit.Sphere(pos=[0.5, -0.3, 0.5], radius=0.05, moving=True, name="drone"),
        labkit.Capsule(start=[0.4, 0, 0.9], end=[0.6, 0, 0.9], radius=0.03),
    ]
    arm = labkit.load_arm("empty", obstacles=obstacles)
    assert {"crate", "drone", "obstacle_2"} <= set(arm.obstacle_names())
    # the capsule spans the segment it was given
    gid = arm.model.geom("obstacle_2").id
    np.testing.assert_allclose(arm.data.geom_xpos[gid], [0.5, 0, 0.9])
    # a moving obstacle moves with its mocap body and the queries see it
    far = arm.min_distance(arm.home, obstacles=["drone"]).distance
    arm.set_obstacle_position("drone", arm.fk(arm.home)[0] + [0.0, 0.0, 0.1])
    assert arm.min_distance(arm.home, obstacles=["drone"]).distance < far
    with pytest.raises(ValueError, match="moving obstacles: drone"):
        arm.set_obstacle_position("crate", [0, 0, 0])
    with pytest.raises(ValueError, match="already exists"):
        labkit.load_arm("table", obstacles=[labkit.Sphere(pos=[0, 0, 1], radius=0.1, name="table")])
    with pytest.raises(ValueError, match="Sphere.radius must be a positive"):
        labkit.load_arm("empty", obstacles=[labkit.Sphere(pos=[0, 0, 1], radius=-1)])

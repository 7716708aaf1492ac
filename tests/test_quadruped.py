"""The quadruped model (ANYmal-C-like sizes, X layout, standing) and the Quadruped API."""

import mujoco
import numpy as np
import pytest

import labkit
from labkit.robots.quadruped import JOINT_NAMES, LEG_NAMES, STAND_POSE
from labkit.robots.scenes import SCENES

HIP_OFFSET = np.array([0.30, 0.10, 0.0])  # HAA axis from the base centre (LF; mirrored)
THIGH = 0.285  # HFE to KFE
SHANK = 0.33  # KFE to the foot centre
FOOT_RADIUS = 0.03
SIGNS = {"LF": (1, 1), "RF": (1, -1), "LH": (-1, 1), "RH": (-1, -1)}  # (x, y) of each hip


@pytest.fixture(scope="module")
def robot():
    return labkit.load_quadruped()


@pytest.fixture(scope="module")
def torque_robot():
    return labkit.load_quadruped(actuation="torque")


def assert_standing(robot, height, tol=0.02):
    z = robot.base_position()[2]
    assert abs(z - height) < tol, f"base height {z:.4f} m, expected {height:.4f} ± {tol} m"
    assert robot.upright() > 0.995, f"base tilted: z axis · world z = {robot.upright():.4f}"
    assert robot.foot_contacts().all(), f"feet on the ground: {robot.foot_contacts()}"


# ------------------------------------------------------------------ standing
def test_position_variant_holds_the_stand_keyframe_for_10_s(robot):
    robot.reset()
    assert robot.actuation == "position"
    np.testing.assert_allclose(robot.data.ctrl, STAND_POSE)
    for _ in range(10):  # 10 x 1 s
        robot.step(500)
        assert_standing(robot, robot.stand_height)
    assert np.linalg.norm(robot.base_position()[:2]) < 0.01
    np.testing.assert_allclose(robot.joint_velocities(), 0, atol=1e-2)


def test_torque_variant_stands_with_stand_controller(torque_robot):
    robot = torque_robot
    robot.reset()
    assert robot.actuation == "torque"
    controller = robot.stand_controller()
    for _ in range(10):
        robot.step(500, controller)
        assert_standing(robot, robot.stand_height)
    # the gravity feed-forward makes the stand pose itself the equilibrium
    np.testing.assert_allclose(robot.joint_positions(), STAND_POSE, atol=1e-3)
    assert np.all(np.abs(controller()) <= robot.torque_limits)


def test_torque_variant_falls_without_a_controller(torque_robot):
    torque_robot.reset()
    torque_robot.step(1000)
    assert torque_robot.base_position()[2] < torque_robot.stand_height - 0.1


def test_drop_from_30_cm_lands_and_settles(robot):
    robot.reset()
    robot.data.qpos[2] += 0.3
    mujoco.mj_forward(robot.model, robot.data)
    lowest = np.inf
    for _ in range(1500):  # 3 s
        robot.step(1)
        lowest = min(lowest, robot.base_position()[2])
    assert lowest < robot.stand_height, "never landed"
    assert lowest > 0.35, f"the base sank to {lowest:.3f} m on landing"
    assert_standing(robot, robot.stand_height)
    linear, angular = robot.base_velocity()
    assert np.linalg.norm(linear) < 0.02 and np.linalg.norm(angular) < 0.05


@pytest.mark.parametrize("scene", SCENES["quadruped"])
@pytest.mark.parametrize("actuation", ["position", "torque"])
def test_every_scene_loads_and_the_robot_stands_on_it(scene, actuation):
    robot = labkit.load_quadruped(scene, actuation=actuation)
    controller = robot.stand_controller() if actuation == "torque" else None
    robot.step(1000, controller)
    assert_standing(robot, robot.stand_height, tol=0.005)


def test_scene_terrain():
    box = labkit.load_quadruped("box").model.geom("box")
    assert box.pos[2] + box.size[2] == pytest.approx(0.2)
    assert box.pos[0] - box.size[0] > 0.5, "the box must start in front of the front feet"
    model = labkit.load_quadruped("steps").model
    steps = [model.geom(g) for g in range(model.ngeom) if model.geom(g).name != "floor"]
    steps = [g for g in steps if model.geom_bodyid[g.id] == 0]
    tops = sorted({round(float(g.pos[2] + g.size[2]), 4) for g in steps})
    rises = np.diff([0.0, *tops])
    assert len(tops) >= 2 and np.all((rises >= 0.05) & (rises <= 0.08)), tops
    for scene in SCENES["quadruped"]:
        model = labkit.load_quadruped(scene).model
        world = model.geom_bodyid == 0
        assert np.all(model.geom_contype[world] == 2) and np.all(model.geom_conaffinity[world] == 1)


# ------------------------------------------------------------------ the model
def test_mass_names_and_limits(robot):
    model = robot.model
    assert robot.total_mass == pytest.approx(50.0, rel=0.1)
    assert [model.actuator(int(i)).name for i in robot.actuator_ids] == list(JOINT_NAMES)
    assert list(robot.actuator_ids) == list(range(12)), "actuators are in joint_names order"
    np.testing.assert_allclose(robot.torque_limits, 80.0)
    np.testing.assert_allclose(model.actuator_forcerange, np.tile([-80.0, 80.0], (12, 1)))
    for leg in LEG_NAMES:
        assert model.site(f"{leg}_foot").id >= 0
        foot = model.geom(f"{leg}_foot")
        assert foot.type == mujoco.mjtGeom.mjGEOM_SPHERE and foot.friction[0] >= 0.8
    assert np.all((robot.lower <= STAND_POSE) & (STAND_POSE <= robot.upper))
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0:  # robot geoms
            assert (model.geom_contype[g], model.geom_conaffinity[g]) == (1, 1), model.geom(g).name


def test_keyframes_hold_the_stand_pose(robot, torque_robot):
    key = robot.model.key("stand")
    np.testing.assert_allclose(key.ctrl, STAND_POSE)
    np.testing.assert_allclose(key.qpos[7:], STAND_POSE, atol=0.1)  # servos yield a little
    np.testing.assert_allclose(torque_robot.model.key("stand").qpos[7:], STAND_POSE)
    # both keyframes rest their feet on the floor (sphere radius plus ~1 mm of contact softness)
    for r in (robot, torque_robot):
        r.reset()
        np.testing.assert_allclose(r.foot_positions()[:, 2], FOOT_RADIUS, atol=2e-3)
        assert r.data.ncon == 4, "only the feet touch anything at the stand pose"


def test_leg_geometry_is_anymal_c_like(robot):
    model = robot.model
    for leg, (sx, sy) in SIGNS.items():
        np.testing.assert_allclose(
            model.body(f"{leg}_hip").pos, HIP_OFFSET * [sx, sy, 1], atol=0.01
        )
        thigh = np.linalg.norm(model.body(f"{leg}_shank").pos)
        shank = np.linalg.norm(model.site(f"{leg}_foot").pos)
        assert thigh == pytest.approx(THIGH, abs=0.01), f"{leg} thigh {thigh}"
        assert shank == pytest.approx(SHANK, abs=0.01), f"{leg} shank {shank}"
        assert model.geom(f"{leg}_foot").size[0] == pytest.approx(FOOT_RADIUS)
        np.testing.assert_allclose(model.geom(f"{leg}_foot").pos, model.site(f"{leg}_foot").pos)


def test_x_layout(robot):
    """Front knees point backwards, hind knees forwards, and the limits keep it so."""
    robot.reset()
    data = robot._kinematics()
    for leg in LEG_NAMES:
        hfe = data.xpos[robot.model.body(f"{leg}_thigh").id]
        knee = data.xpos[robot.model.body(f"{leg}_shank").id]
        foot = robot.foot_position(leg)
        if leg.endswith("F"):
            assert knee[0] < min(hfe[0], foot[0]), f"{leg} knee must point backwards"
        else:
            assert knee[0] > max(hfe[0], foot[0]), f"{leg} knee must point forwards"
    kfe = robot.model.jnt_range[[robot.model.joint(f"{leg}_KFE").id for leg in LEG_NAMES]]
    assert np.all(kfe[:2, 1] <= 0) and np.all(kfe[2:, 0] >= 0)


# -------------------------------------------------------------------- queries
def random_state(robot, seed):
    rng = np.random.default_rng(seed)
    robot.reset()
    robot.data.qpos[:3] = rng.uniform(-1, 1, 3)
    quat = rng.normal(size=4)
    robot.data.qpos[3:7] = quat / np.linalg.norm(quat)
    robot.data.qpos[robot.qpos_adr] = rng.uniform(robot.lower, robot.upper)
    robot.data.qvel[:] = rng.normal(size=robot.model.nv)


def test_base_inertia_matches_a_sum_over_bodies(robot):
    model = robot.model
    data = mujoco.MjData(model)
    for seed in range(5):
        random_state(robot, seed)
        data.qpos[:] = robot.data.qpos
        mujoco.mj_kinematics(model, data)
        bodies = [b for b in range(model.nbody) if model.body_rootid[b] == robot.base_id]
        masses = model.body_mass[bodies]
        com = masses @ data.xipos[bodies] / masses.sum()
        inertia = np.zeros((3, 3))
        for b in bodies:
            rot = data.ximat[b].reshape(3, 3)
            r = data.xipos[b] - com
            inertia += rot @ np.diag(model.body_inertia[b]) @ rot.T
            inertia += model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        base_rot = robot.base_rotation()
        np.testing.assert_allclose(robot.base_inertia(), base_rot.T @ inertia @ base_rot, atol=1e-6)
        np.testing.assert_allclose(robot.com_position(), com, atol=1e-9)
    robot.reset()


def test_state_getters(robot):
    random_state(robot, 7)
    qpos, qvel = robot.data.qpos, robot.data.qvel
    rot = robot.base_rotation()
    np.testing.assert_allclose(robot.base_position(), qpos[:3])
    np.testing.assert_allclose(robot.base_quaternion(), qpos[3:7])
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    linear, angular = robot.base_velocity()
    np.testing.assert_allclose(linear, qvel[:3])
    np.testing.assert_allclose(angular, rot @ qvel[3:6])  # MuJoCo stores ω in base axes
    np.testing.assert_allclose(robot.joint_positions(), qpos[7:])
    np.testing.assert_allclose(robot.joint_velocities(), qvel[6:])
    # positions come from the current qpos even before mj_forward has run
    data = mujoco.MjData(robot.model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(robot.model, data)
    feet = data.site_xpos[[robot.model.site(f"{leg}_foot").id for leg in LEG_NAMES]]
    np.testing.assert_allclose(robot.foot_positions(), feet)
    np.testing.assert_allclose(robot.foot_position("RH"), feet[3])
    hips = robot.hip_positions()
    for k, (sx, sy) in enumerate(SIGNS.values()):
        np.testing.assert_allclose(hips[k], qpos[:3] + rot @ (HIP_OFFSET * [sx, sy, 1]), atol=1e-12)
    robot.reset()


def test_foot_jacobians_predict_foot_velocities(robot):
    random_state(robot, 3)
    jac = robot.foot_jacobians()
    before = robot.foot_positions()
    dt = 1e-6
    mujoco.mj_integratePos(robot.model, robot.data.qpos, robot.data.qvel, dt)
    velocity = (robot.foot_positions() - before) / dt
    np.testing.assert_allclose(jac @ robot.data.qvel, velocity.ravel(), atol=1e-4)
    robot.reset()


def test_set_joint_targets(robot):
    robot.reset()
    robot.set_joint_targets({"LF": [0.1, 0.5, -1.0]})
    np.testing.assert_allclose(robot.data.ctrl[:3], [0.1, 0.5, -1.0])
    np.testing.assert_allclose(robot.data.ctrl[3:], STAND_POSE[3:])
    robot.set_joint_targets(robot.stand_pose)
    np.testing.assert_allclose(robot.data.ctrl, STAND_POSE)


# --------------------------------------------------------------------- errors
def test_bad_inputs_give_clear_errors(robot, torque_robot):
    with pytest.raises(ValueError, match="flat, box, steps"):
        labkit.load_quadruped("moon")
    with pytest.raises(ValueError, match="position, torque"):
        labkit.load_quadruped(actuation="velocity")
    with pytest.raises(ValueError, match=r"shape \(12,\)"):
        robot.set_joint_targets(np.zeros(11))
    with pytest.raises(ValueError, match="finite"):
        robot.set_joint_targets(np.full(12, np.nan))
    with pytest.raises(ValueError, match="12 numbers"):
        robot.set_joint_targets("stand")
    with pytest.raises(ValueError, match="valid legs: LF, RF, LH, RH"):
        robot.set_joint_targets({"FL": [0, 0.4, -0.8]})
    with pytest.raises(ValueError, match="3 finite numbers"):
        robot.set_joint_targets({"LF": [0, 0.4]})
    with pytest.raises(ValueError, match="valid legs: LF, RF, LH, RH"):
        robot.foot_position("front_left")
    with pytest.raises(ValueError, match="actuation='position'"):
        torque_robot.set_joint_targets(STAND_POSE)
    with pytest.raises(ValueError, match="actuation='torque'"):
        robot.stand_controller()
    with pytest.raises(ValueError, match="non-negative"):
        torque_robot.stand_controller(kp=-1.0)
    with pytest.raises(ValueError, match="12 numbers"):
        torque_robot.stand_controller(kd=np.ones(3))
    with pytest.raises(
        ValueError, match=r"^n \(physics steps\) must be a whole number >= 0, got 1\.5$"
    ):
        robot.step(1.5)
    with pytest.raises(
        ValueError, match=r"^n \(physics steps\) must be a whole number >= 0, got -1$"
    ):
        robot.step(-1)
    with pytest.raises(ValueError, match="controller output"):
        robot.step(1, controller=lambda: np.zeros(3))
    with pytest.raises(ValueError, match="load_quadruped"):
        labkit.Quadruped(labkit.load_arm().model)

"""The tracker of notebook 06 (labkit.cito.tracking) on plans built here: a stand, a sway of
the CoM on fixed feet, a static crawl, and plans the robot cannot follow."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import labkit  # noqa: E402
from labkit.cito import Plan, SrbModel  # noqa: E402
from labkit.cito.tracking import (  # noqa: E402
    LegKinematics,
    Tracking,
    TrackingGains,
    plan_torques,
    track,
)
from labkit.cito.views import (  # noqa: E402
    plot_torque_demand,
    plot_tracking,
    tracking_title,
    tracking_video,
)


@pytest.fixture(scope="module")
def robot():
    return labkit.load_quadruped(actuation="torque")


@pytest.fixture(scope="module")
def model(robot):
    return SrbModel.from_quadruped(robot)


# ------------------------------------------------------------------ plans
def _stand_state(model: SrbModel) -> np.ndarray:
    """At rest, feet on the ground (centres one foot radius up)."""
    return model.stand_state(model.foot_radius - model.feet[:, 2].mean())


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _forces(model: SrbModel, com, acceleration, feet, stance) -> np.ndarray:
    """The least-norm forces (4, 3) on the ``stance`` feet that give the CoM ``acceleration``
    and no angular acceleration: Σ f = m (c̈ − g), Σ (r − c) × f = 0, in a friction
    pyramid (μ 0.6) with f^N ≥ 0 (a small QP)."""
    legs = np.flatnonzero(stance)
    a = np.zeros((6, 3 * len(legs)))
    for j, k in enumerate(legs):
        a[:3, 3 * j : 3 * j + 3] = np.eye(3)
        a[3:, 3 * j : 3 * j + 3] = _skew(feet[k] - com)
    wrench = np.concatenate([model.mass * (acceleration - model.gravity), np.zeros(3)])
    rows = []
    for j in range(len(legs)):
        for axis in (0, 1):
            for sign in (1.0, -1.0):
                row = np.zeros(3 * len(legs))
                row[3 * j + 2], row[3 * j + axis] = 0.6, -sign
                rows.append(row)
    g = np.array(rows)
    start = np.linalg.lstsq(a, wrench, rcond=None)[0]
    solved = minimize(
        lambda f: f @ f,
        start,
        jac=lambda f: 2 * f,
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda f: a @ f - wrench, "jac": lambda f: a},
            {"type": "ineq", "fun": lambda f: g @ f, "jac": lambda f: g},
        ],
    )
    forces = np.zeros((4, 3))
    forces[legs] = solved.x.reshape(-1, 3)
    return forces


def stand_plan(model: SrbModel, duration: float = 1.0, dt: float = 0.05) -> Plan:
    n = int(round(duration / dt))
    u = np.zeros(24)
    u[[2, 5, 8, 11]] = model.weight / 4
    return Plan(dt, np.tile(_stand_state(model), (n + 1, 1)), np.tile(u, (n, 1)))


def sway_plan(model: SrbModel, amplitude=0.05, period=1.0, cycles=2, dt=0.05) -> Plan:
    """The CoM y = a sin(2π t / T) on fixed feet, forces from Newton–Euler at mid-interval."""
    n = int(round(period * cycles / dt))
    x0 = _stand_state(model)
    feet = x0[12:24].reshape(4, 3)
    w, t = 2 * np.pi / period, dt * np.arange(n + 1)
    states = np.tile(x0, (n + 1, 1))
    states[:, 1] = amplitude * np.sin(w * t)
    states[:, 7] = amplitude * w * np.cos(w * t)
    inputs = np.zeros((n, 24))
    for k in range(n):
        middle = (k + 0.5) * dt
        com = x0[:3] + [0.0, amplitude * np.sin(w * middle), 0.0]
        acceleration = np.array([0.0, -amplitude * w**2 * np.sin(w * middle), 0.0])
        inputs[k, :12] = _forces(model, com, acceleration, feet, np.ones(4, bool)).ravel()
    return Plan(dt, states, inputs)


def _min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def crawl_plan(model: SrbModel, stride=0.15, shift=0.6, swing=0.4, lift=0.08, dt=0.05) -> Plan:
    """A static crawl, legs LH, LF, RH, RF: the CoM shifts (minimum jerk) to the centroid
    of the three feet that stay, then the fourth swings ``stride`` forward on a
    minimum-jerk arc ``lift`` high; a last shift to the middle. 4.6 s, 0.15 m."""
    x0 = _stand_state(model)
    feet, com, t = x0[12:24].reshape(4, 3).copy(), x0[:3].copy(), 0.0
    phases = []  # (start, end, CoM from, CoM to, swinging leg or None, feet)
    for leg in (2, 0, 3, 1):
        target = np.append(np.delete(feet, leg, axis=0).mean(axis=0)[:2], com[2])
        phases += [(t, t + shift, com, target, None, feet.copy())]
        com, t = target, t + shift
        phases += [(t, t + swing, com, com, leg, feet.copy())]
        feet[leg, 0] += stride
        t += swing
    target = np.append(feet.mean(axis=0)[:2], com[2])
    phases += [(t, t + shift, com, target, None, feet.copy())]
    n = int(round((t + shift) / dt))

    def at(time):
        start, end, c0, c1, leg, r0 = next(p for p in phases if time <= p[1] + 1e-9)
        length = end - start
        p, v = _min_jerk((time - start) / length)
        a = (c1 - c0) * _acceleration((time - start) / length) / length**2
        r, rd, stance = r0.copy(), np.zeros((4, 3)), np.ones(4, bool)
        if leg is not None:
            s = np.clip((time - start) / length, 0.0, 1.0)
            stance[leg] = False
            r[leg, 0] += stride * p
            rd[leg, 0] = stride * v / length
            r[leg, 2] += lift * 64 * s**3 * (1 - s) ** 3
            rd[leg, 2] = lift * 192 * (s**2 * (1 - s) ** 3 - s**3 * (1 - s) ** 2) / length
        return c0 + (c1 - c0) * p, (c1 - c0) * v / length, a, r, rd, stance

    states, inputs = np.tile(x0, (n + 1, 1)), np.zeros((n, 24))
    for k in range(n + 1):
        c, cd, _, r, rd, _ = at(k * dt)
        states[k, 0:3], states[k, 6:9] = c, cd
        states[k, 12:24], states[k, 24:36] = r.ravel(), rd.ravel()
    for k in range(n):
        c, _, a, r, _, stance = at((k + 0.5) * dt)
        inputs[k, :12] = _forces(model, c, a, r, stance).ravel()
    return Plan(dt, states, inputs)


def _acceleration(s):
    s = np.clip(s, 0.0, 1.0)
    return 60 * s - 180 * s**2 + 120 * s**3


# ------------------------------------------------------------------ tests
def test_leg_inverse_kinematics_inverts_mujoco(robot):
    legs = LegKinematics(robot)
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(300):
        q = np.column_stack(
            [
                rng.uniform(-0.6, 0.6, 4),
                rng.uniform(-1.5, 1.5, 4),
                legs.knee_sign * rng.uniform(0.1, 2.5, 4),
            ]
        ).ravel()
        hfe, kfe = q[1::3], q[2::3]
        if np.any(-legs.thigh * np.cos(hfe) - legs.shank * np.cos(hfe + kfe) > -0.05):
            continue  # a foot above its hip: outside the closed form's branch
        robot.data.qpos[robot.qpos_adr] = q
        feet = (robot.foot_positions() - robot.base_position()) @ robot.base_rotation()
        np.testing.assert_allclose(legs.inverse(feet), q, atol=1e-9)
        checked += 1
    robot.reset()
    assert checked > 50


def test_the_stand_is_held(robot, model):
    result = track(stand_plan(model), robot)
    # measured: CoM error max 0.1 cm, final 0.1 cm
    assert result.success and not result.fell
    assert result.com_max < 0.01
    assert result.contact_agreement == 1.0


def test_the_sway_is_tracked_and_the_forces_matter(robot, model):
    plan = sway_plan(model)
    result = track(plan, robot)
    # measured: CoM error max 0.4 cm, RMS 0.3 cm, orientation max 0.6°
    assert result.success
    assert result.com_max < 0.02
    assert result.orientation_max < np.radians(3)
    # without the planned forces and the base feedback the joint PD alone sags: RMS 11.0 cm
    weak = track(plan, robot, gains=TrackingGains(feedforward=False, feedback=False))
    assert weak.com_rms > 3 * result.com_rms


def test_a_static_crawl_walks(robot, model):
    plan = crawl_plan(model)
    result = track(plan, robot)
    # measured (the defaults: feet on the plan's schedule, the base wrench shared by the QP
    # with torque limits): CoM error RMS 0.8 cm, max 2.1 cm, final 1.4 cm; feet RMS 2.4 cm;
    # least squares instead of the QP RMS 1.8 cm; Hermite feet through the knots RMS 0.7 cm;
    # without the base feedback RMS 4.1 cm; with feedback gains 100/20 it fell
    assert result.success
    assert result.com_rms < 0.04
    assert result.com[-1, 0] > 0.12  # the plan goes 0.15 m forward


def test_the_feet_follow_the_contact_schedule(robot, model):
    """A stance foot is planted where the plan puts it at the end of its first stance
    interval; a swing lifts it at least ``swing`` m, even where the plan's knots keep it on
    the ground; ``swing=None`` goes through the knots instead."""
    stand = stand_plan(model, duration=0.6, dt=0.1)
    inputs = stand.inputs.copy()
    inputs[2:4, 2] = 0.0  # LF carries nothing over [0.2, 0.4] s: a swing
    inputs[2:4, [5, 8, 11]] = model.weight / 3
    plan = Plan(stand.dt, stand.states, inputs)
    ground = plan.states[0, 14]
    lifted = track(plan, robot, duration=0.5, swing=0.05)
    t = lifted.times
    middle = np.argmin(np.abs(t - 0.3))
    # the minimum-jerk swing with its 64 h s³ (1 − s)³ bump: h above the ground at mid-swing
    assert lifted.feet_planned[middle, 0, 2] == pytest.approx(ground + 0.05, abs=1e-9)
    stance = (t < 0.2) | (t >= 0.4)
    planted = np.broadcast_to(plan.states[1, 12:15], (int(stance.sum()), 3))
    np.testing.assert_allclose(lifted.feet_planned[stance, 0], planted, atol=1e-12)
    np.testing.assert_allclose(lifted.feet_planned[:, 1:], np.broadcast_to(
        plan.states[0, 15:24].reshape(3, 3), (len(t), 3, 3)), atol=1e-12)  # fmt: skip
    # the robot's foot went up: measured 3.2 cm at mid-swing (the PD lags a 0.2 s swing)
    assert lifted.feet[middle, 0, 2] > ground + 0.02
    knots = track(plan, robot, duration=0.5, swing=None)
    assert np.abs(knots.feet_planned[:, 0, 2] - ground).max() < 1e-12
    with pytest.raises(ValueError, match="swing"):
        track(plan, robot, swing=-0.01)


@pytest.mark.parametrize("rise", [0.1, -0.1], ids=["up a step", "down a step"])
def test_a_swing_changes_height_on_the_side_of_the_higher_end(model, rise):
    """Up a step the foot reaches the higher end's height within the first half of the swing
    and stays above it, so that it crosses an edge anywhere in the second half above the top
    (down a step the same, mirrored); at mid-swing it is ``lift`` above that height."""
    from labkit.cito.tracking import _FootPath

    stand = stand_plan(model, duration=0.6, dt=0.1)
    states = stand.states.copy()
    states[4:, 14] += rise  # LF lands 10 cm higher (lower) at x(4) on
    plan = Plan(stand.dt, states, stand.inputs)
    contacts = np.ones(plan.knots, dtype=bool)
    contacts[2:4] = False  # a swing over [0.2, 0.4] s
    path = _FootPath(plan, contacts, 0, 0.04)
    low, high = sorted([states[0, 14], states[0, 14] + rise])
    s = np.linspace(0.0, 1.0, 201)
    z = np.array([path.at(0.2 + 0.2 * v)[0][2] for v in s])
    near_high = s >= 0.5 if rise > 0 else s <= 0.5
    assert np.all(z[near_high] >= high - 1e-12)
    assert z[100] == pytest.approx(high + 0.04, abs=1e-12)
    assert z.min() >= low - 1e-12
    # the velocity is the position's derivative (central differences, 1e-6 s)
    t, h = 0.27, 1e-6
    numeric = (path.at(t + h)[0] - path.at(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(path.at(t)[1], numeric, atol=1e-5)


def test_a_task_scene_has_its_block_and_obstacles(model):
    from labkit.cito import navigate, scene_robot, step_up

    task = step_up(model, 0.1)
    robot = scene_robot(task)
    m = robot.model
    block = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "block")
    x0, x1, y0, y1, top = task.terrain.block
    np.testing.assert_allclose(m.geom_size[block], [(x1 - x0) / 2, (y1 - y0) / 2, top / 2])
    np.testing.assert_allclose(m.geom_pos[block], [(x0 + x1) / 2, (y0 + y1) / 2, top / 2])
    assert robot.actuation == "torque"
    around = scene_robot(navigate(model))
    cylinder = mujoco.mj_name2id(around.model, mujoco.mjtObj.mjOBJ_GEOM, "cylinder_0")
    assert around.model.geom_type[cylinder] == mujoco.mjtGeom.mjGEOM_CAPSULE
    assert around.model.geom_size[cylinder, 0] == pytest.approx(navigate(model).obstacles[0, 2])
    with pytest.raises(TypeError, match="Task"):
        scene_robot("step up")


def test_a_jump_of_the_reference_is_a_failure(robot, model):
    stand = stand_plan(model)
    states = stand.states.copy()
    states[5:, 0] += 0.5  # the CoM 0.5 m ahead from knot 5 on, feet left behind
    result = track(Plan(stand.dt, states, stand.inputs), robot)
    # measured: fell at 0.61 s, CoM error max 49 cm
    assert not result.success
    assert result.com_max > 0.3
    assert "fell" in repr(result) or "from the plan's final CoM" in repr(result)


def test_forces_that_pull_are_not_applied(robot, model):
    stand = stand_plan(model, duration=0.5)
    pulling = stand.inputs.copy()
    pulling[:, [2, 5, 8, 11]] *= -1.0  # the ground pulling each foot down with m g / 4
    gains = TrackingGains(feedback=False)
    pulled = track(Plan(stand.dt, stand.states, pulling), robot, gains=gains)
    # a foot is in the plan's stance when it carries f^N > 1 N: none here, and the run is
    # the one without any forces: the motors never make the ground pull
    assert not pulled.contacts_planned.any() and pulled.contact_agreement == 0.0
    unloaded = track(Plan(stand.dt, stand.states, 0 * pulling), robot, gains=gains)
    np.testing.assert_allclose(pulled.com, unloaded.com, atol=1e-12)
    # measured: on the joint PD alone the body sags 1.3 cm, 0.1 cm with the stand's forces
    assert pulled.com_max > 3 * track(stand, robot, gains=gains).com_max


def test_plan_torques(robot, model):
    stand = plan_torques(stand_plan(model), robot)
    assert stand.shape == (20, 12)
    # measured: 16.7 N·m at most on the stand, knees holding the body
    assert np.abs(stand).max() < 30
    heavy = stand_plan(model)
    heavy = Plan(heavy.dt, heavy.states, 4 * heavy.inputs)
    assert np.abs(plan_torques(heavy, robot)).max() > 2 * np.abs(stand).max()


def test_the_result_reads(robot, model):
    result = track(stand_plan(model, duration=0.2), robot)
    assert isinstance(result, Tracking)
    text = repr(result)
    assert "CoM error" in text and "reached" in text
    assert result.times.shape == (101,) and result.feet.shape == (101, 4, 3)
    assert result.qpos.shape == (101, robot.model.nq)
    longer = track(stand_plan(model, duration=0.2), robot, duration=0.3)  # holds the end
    assert longer.times.shape == (151,) and longer.success


def test_bad_input(robot, model):
    plan = stand_plan(model, duration=0.1)
    with pytest.raises(TypeError, match="Plan"):
        track(plan.states, robot)
    with pytest.raises(TypeError, match="Quadruped"):
        track(plan, labkit.load_arm())
    with pytest.raises(ValueError, match="torque"):
        track(plan, labkit.load_quadruped())
    with pytest.raises(ValueError, match="duration"):
        track(plan, robot, duration=-1.0)
    with pytest.raises(ValueError, match="com_kp"):
        TrackingGains(com_kp=-1.0)
    with pytest.raises(TypeError, match="gains"):
        track(plan, robot, gains={"com_kp": 1.0})


def test_tracking_title_says_what_happened_in_words(robot, model):
    from dataclasses import replace

    result = track(stand_plan(model, duration=0.2), robot)
    fell = replace(result, fell=True, fall_time=1.375, reached=False)
    assert tracking_title(fell, "walk") == "walk, 0.2 s: fell at 1.38 s"
    reached = replace(result, fell=False, reached=True, final_com_error=0.043)
    assert tracking_title(reached) == "0.2 s plan: reached, 4.3 cm from the plan's final CoM"
    missed = replace(result, fell=False, reached=False, final_com_error=0.12)
    assert tracking_title(missed, "walk") == (
        "walk, 0.2 s: stayed up, 12.0 cm from the plan's final CoM"
    )


def test_plot_and_video(robot, model):
    result = track(stand_plan(model, duration=0.2), robot)
    figure = plot_tracking(result, name="standing")
    assert len(figure.axes) == 4
    # a title in words, not the result's repr
    assert figure.get_suptitle() == tracking_title(result, "standing")
    assert figure.get_suptitle().startswith("standing, 0.2 s: ")
    frames = tracking_video(result, robot, fps=10, width=80, height=60)
    assert frames.shape == (3, 60, 80, 3) and frames.dtype == np.uint8
    bare = tracking_video(result, robot, fps=10, width=80, height=60, plan=False)
    assert np.any(frames != bare)  # the plan's CoM and feet are drawn
    with pytest.raises(TypeError, match="Tracking"):
        plot_tracking(stand_plan(model))
    plan = stand_plan(model, duration=0.2)
    ax = plot_torque_demand(plan, plan_torques(plan, robot))
    assert "0 of 4 intervals" in ax.get_title()
    with pytest.raises(ValueError, match="torques"):
        plot_torque_demand(plan, np.zeros((3, 12)))


def test_a_plan_is_posed_where_it_says(robot, model):
    """``plan_poses`` puts the CoM on the plan's curve and the planted feet on their places
    (the legs by IK), without touching the robot it is given; ``plan_video`` renders them."""
    from labkit.cito import plan_poses
    from labkit.cito.views import plan_video

    stand = stand_plan(model, duration=0.6, dt=0.1)
    states = stand.states.copy()
    states[:, 0] += np.linspace(0.0, 0.05, len(states))  # the body moves 5 cm forward
    inputs = stand.inputs.copy()
    inputs[2:4, 2] = 0.0  # LF swings over [0.2, 0.4] s
    plan = Plan(stand.dt, states, inputs)
    before = robot.data.qpos.copy()
    times = np.array([0.0, 0.1, 0.3, 0.5])
    qpos = plan_poses(plan, times, robot)
    np.testing.assert_array_equal(robot.data.qpos, before)
    assert qpos.shape == (4, robot.model.nq)
    data = mujoco.MjData(robot.model)
    for row, t in zip(qpos, times, strict=True):
        data.qpos[:] = row
        mujoco.mj_fwdPosition(robot.model, data)
        k = int(round(t / plan.dt))
        # measured: 1e-9 m after the fixed-point rounds
        np.testing.assert_allclose(data.subtree_com[robot.base_id], plan.com[k], atol=1e-6)
        feet = data.site_xpos[robot.foot_sites]
        if t < 0.2 or t >= 0.4:  # LF planted
            np.testing.assert_allclose(feet[0], plan.states[1, 12:15], atol=1e-6)
        else:
            assert feet[0, 2] > plan.states[1, 14] + 0.01  # mid-swing: lifted
        np.testing.assert_allclose(feet[1:], plan.states[1, 15:24].reshape(3, 3), atol=1e-6)
    frames = plan_video(plan, robot, fps=10, width=80, height=60)
    assert frames.shape == (7, 60, 80, 3) and frames.dtype == np.uint8
    assert np.any(frames[0] != frames[3])  # the body and the foot moved
    with pytest.raises(TypeError, match="Plan"):
        plan_video(stand_plan(model).states, robot)
    with pytest.raises(ValueError, match="fps"):
        plan_video(plan, robot, fps=0)

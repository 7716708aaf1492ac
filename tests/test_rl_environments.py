"""The environments of notebook 05 (labkit.rl): specs, seeds, rewards, falls, parallel rollouts."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from dm_control.suite import cartpole

import labkit
from labkit.returns import by_tag, by_value
from labkit.rl import (
    ENVIRONMENTS,
    Episode,
    ParallelRollouts,
    flatten_observation,
    franka_reach,
    make,
    make_policy,
    observation_size,
    parameter_shape,
    quadruped_walk,
    reseed,
    rollout,
)
from labkit.robots.ik import inverse_kinematics
from labkit.robots.quadruped import STAND_POSE

#: observation size, action size, action bound of each environment
SPECS = {
    "cartpole/swingup": (5, 1, 1.0),
    "franka/reach": (17, 7, franka_reach.MAX_JOINT_SPEED),
    "quadruped/walk": (36, 12, quadruped_walk.MAX_RESIDUAL),
}


def _zero(env):
    return np.zeros(env.action_spec().shape)


# ------------------------------------------------------------------ specs and seeds
@pytest.mark.parametrize("name", ENVIRONMENTS)
def test_specs(name):
    n, m, bound = SPECS[name]
    env = make(name, seed=0)
    spec = env.action_spec()
    assert spec.shape == (m,)
    np.testing.assert_array_equal(spec.minimum, -bound)
    np.testing.assert_array_equal(spec.maximum, bound)
    assert observation_size(env) == n
    first = env.reset()
    assert first.first()
    x = flatten_observation(first.observation)
    assert x.shape == (n,) and np.all(np.isfinite(x))
    for key, array in first.observation.items():
        assert env.observation_spec()[key].shape == array.shape


@pytest.mark.parametrize("name", ENVIRONMENTS)
def test_a_seed_gives_the_same_first_observation_and_other_seeds_others(name):
    first = [flatten_observation(make(name, seed=s).reset().observation) for s in (7, 7, 8)]
    np.testing.assert_array_equal(first[0], first[1])
    assert not np.allclose(first[0], first[2])
    # reseed() on a used environment starts the episode a fresh environment starts
    env = make(name, seed=8)
    env.reset()
    env.reset()
    reseed(env, 7)
    np.testing.assert_array_equal(flatten_observation(env.reset().observation), first[0])


def test_cartpole_is_the_suites_own_swing_up():
    env = make("cartpole/swingup", seed=0)
    assert type(env.task) is cartpole.Balance
    env.reset()
    assert env.physics.pole_angle_cosine()[0] < -0.99  # it starts hanging
    steps = 0
    while not env.step(_zero(env)).last():
        steps += 1
    assert steps + 1 == 1000  # 10 s of 0.01 s steps


def test_episode_limits():
    assert make("franka/reach", seed=0, time_limit=1.0) is not None
    for name, steps in (("franka/reach", 60), ("quadruped/walk", 500)):
        episode = rollout(make(name, seed=0), lambda x, m=SPECS[name][1]: np.zeros(m), seed=0)
        assert episode.length == steps and not episode.terminated


def test_bad_names_and_options_raise():
    with pytest.raises(ValueError, match="valid names: cartpole/swingup, franka/reach"):
        make("cartpole/balance")
    with pytest.raises(ValueError, match="valid options: time_limit"):
        make("cartpole/swingup", command=1.0)
    with pytest.raises(ValueError, match="unknown options speed for quadruped/walk"):
        make("quadruped/walk", speed=1.0)
    with pytest.raises(ValueError, match="seed"):
        make("franka/reach", seed=-1)


# --------------------------------------------------------------------- Franka reach
def test_franka_reward_is_minus_the_distance():
    env = make("franka/reach", seed=0)
    env.reset()
    physics, task = env.physics, env.task
    ee = physics.ee_position()
    physics.named.model.site_pos["target"] = ee  # the target reached: the best reward
    assert task.get_reward(physics) == pytest.approx(0.0, abs=1e-12)
    physics.named.model.site_pos["target"] = ee + [0.0, 0.3, 0.4]
    assert task.get_reward(physics) == pytest.approx(-0.5)
    np.testing.assert_allclose(task.get_observation(physics)["to_target"], [0.0, 0.3, 0.4])


def test_franka_targets_lie_in_the_box_and_every_corner_is_reachable():
    lower, upper = franka_reach.TARGET_BOX
    env = make("franka/reach", seed=1)
    targets = []
    for _ in range(20):
        env.reset()
        targets.append(env.physics.target_position())
    targets = np.array(targets)
    assert np.all(targets >= lower) and np.all(targets <= upper)
    assert np.all(targets.std(axis=0) > 0.05)  # spread over the box (a 0.3 m side: 0.087)
    arm = labkit.load_arm("empty")
    for corner in itertools.product(*zip(lower, upper, strict=True)):
        q = inverse_kinematics(arm, np.array(corner))
        assert np.linalg.norm(arm.fk(q)[0] - corner) < 1e-4, corner
        assert not arm.in_collision(q), corner


def test_franka_actions_are_joint_velocities():
    env = make("franka/reach", seed=0)
    q0 = env.reset().observation["joint_angles"]
    for _ in range(10):  # zero velocity: the servos hold the arm where it is, but for their
        timestep = env.step(np.zeros(7))  # sag under gravity (τ_g / kp: 0.0063 rad measured)
    np.testing.assert_allclose(timestep.observation["joint_angles"], q0, atol=0.01)
    np.testing.assert_allclose(timestep.observation["joint_velocities"], 0, atol=1e-3)
    velocity = np.array([0.5, 0.0, 0.0, -0.5, 0.0, 0.0, 0.5])
    for _ in range(20):  # 1 s
        timestep = env.step(velocity)
    moved = timestep.observation["joint_angles"] - q0
    # the integrated reference leads by half a control step: 0.012 rad measured, bound a Δt
    np.testing.assert_allclose(moved, velocity * 1.0, atol=0.5 * franka_reach.CONTROL_TIMESTEP)
    # actions beyond the bound are clipped to ±1 rad/s
    q1 = timestep.observation["joint_angles"]
    for _ in range(4):
        timestep = env.step(np.full(7, 0.0) + np.eye(7)[0] * 50.0)
    assert timestep.observation["joint_angles"][0] - q1[0] == pytest.approx(0.2, abs=0.03)


def test_a_jacobian_controller_reaches_the_target():
    """The reward and observation make the task solvable: a Jacobian pseudo-inverse
    controller on the observation ends within 1 mm (measured 0.02–0.07 mm on seeds 0–4)."""
    arm = labkit.load_arm("empty")

    def policy(x):
        q, error = x[:7], x[14:]
        jac = arm.jacobian(q)[:3]
        return 3 * jac.T @ np.linalg.solve(jac @ jac.T + 1e-4 * np.eye(3), error)

    env = make("franka/reach", seed=0)
    for seed in range(3):
        episode = rollout(env, policy, seed=seed)
        assert np.linalg.norm(episode.observations[-1, 14:]) < 1e-3
        assert episode.rewards[-1] > -1e-3 and episode.total_return > episode.rewards[0] * 60


def test_a_linear_policy_solves_franka_reach():
    """The task is within a linear policy's reach: a = 2 J⁺(q_home) to_target, written on the
    normalised observation z = (x − μ) / σ (W = G diag σ, bias b = G μ), ends within 2 cm of every
    target (measured: 40 of 40, median 0.7 mm, on seeds 0–39; 10 here)."""
    arm = labkit.load_arm("empty")
    jac = arm.jacobian(arm.home)[:3]
    gain = np.zeros((7, 17))
    gain[:, 14:] = 2 * jac.T @ np.linalg.inv(jac @ jac.T + 1e-4 * np.eye(3))
    mean, std = np.linspace(-1, 1, 17), np.linspace(0.5, 2, 17)
    theta = np.column_stack([gain * std, gain @ mean])
    policy = make_policy("linear", theta, 17, 7, mean=mean, std=std)
    env = make("franka/reach", seed=0)
    for seed in range(10):
        episode = rollout(env, policy, seed=seed)
        assert np.linalg.norm(episode.observations[-1, 14:]) < 0.02


# ------------------------------------------------------------------- quadruped walk
def test_quadruped_reward_on_hand_made_states():
    env = make("quadruped/walk", seed=0)
    env.reset()
    physics, task = env.physics, env.task
    task.before_step(np.zeros(12), physics)
    physics.data.qvel[0] = 0.3
    assert task.get_reward(physics) == pytest.approx(0.3)
    physics.data.qvel[0] = 2.0  # faster than the 1 m/s command earns nothing more
    assert task.get_reward(physics) == pytest.approx(1.0)
    physics.data.qvel[0] = -0.4
    assert task.get_reward(physics) == pytest.approx(-0.4)
    task.before_step(np.full(12, 0.5), physics)  # action cost 0.01 ‖a‖² = 0.01 · 12 · 0.25
    np.testing.assert_allclose(physics.data.ctrl, STAND_POSE + 0.5)
    assert task.get_reward(physics) == pytest.approx(-0.4 - 0.03)
    task.before_step(np.full(12, 3.0), physics)  # clipped to the ±0.5 rad residual
    assert task.get_reward(physics) == pytest.approx(-0.4 - 0.03)
    assert task.get_termination(physics) is None
    physics.data.qpos[2] = 0.25  # below the fall height
    physics.forward()
    assert task.get_termination(physics) == 0.0
    assert task.get_reward(physics) == pytest.approx(-0.4 - 0.03 - quadruped_walk.FALL_PENALTY)


def test_quadruped_tilted_past_60_degrees_has_fallen():
    env = make("quadruped/walk", seed=0)
    env.reset()
    physics = env.physics
    for angle, fallen in ((np.radians(55), False), (np.radians(65), True)):
        physics.data.qpos[3:7] = [np.cos(angle / 2), np.sin(angle / 2), 0, 0]
        physics.forward()
        assert physics.fallen() is fallen
        np.testing.assert_allclose(physics.torso_orientation(), [0, np.sin(angle), np.cos(angle)])


def test_quadruped_stands_on_zero_actions_and_a_fall_ends_the_episode():
    env = make("quadruped/walk", seed=0, time_limit=2.0)
    standing = rollout(env, lambda x: np.zeros(12), seed=0)
    assert standing.length == 100 and not standing.terminated
    assert np.all(standing.observations[:, 24] > 0.57)  # torso height: it stands at 0.586 m
    # servos off: the robot collapses (0.54 s measured), the episode ends on the fall
    env.physics.model.actuator_gainprm[:, 0] = 0
    env.physics.model.actuator_biasprm[:, 1:3] = 0
    limp = rollout(env, lambda x: np.zeros(12), seed=0)
    assert limp.terminated and limp.length < 50
    assert limp.rewards[-1] < -quadruped_walk.FALL_PENALTY + 1
    assert np.all(limp.rewards[:-1] > -1)


def test_quadruped_gait_clock():
    env = make("quadruped/walk", seed=0)
    assert "gait_clock" in env.reset().observation
    for _ in range(7):
        timestep = env.step(np.zeros(12))
    phase = 2 * np.pi * quadruped_walk.GAIT_FREQUENCY * 7 * quadruped_walk.CONTROL_TIMESTEP
    np.testing.assert_allclose(timestep.observation["gait_clock"], [np.sin(phase), np.cos(phase)])
    assert observation_size(make("quadruped/walk", gait_clock=False)) == 34


# --------------------------------------------------------------- episodes, rollouts
def test_rollout_records_the_episode():
    env = make("franka/reach", seed=0)
    episode = rollout(env, lambda x: np.full(7, 5.0), seed=4, max_steps=12)
    assert episode.length == 12 and episode.observations.shape == (13, 17)
    np.testing.assert_array_equal(episode.actions, 1.0)  # clipped to the spec
    assert episode.total_return == pytest.approx(episode.rewards.sum())
    assert not episode.terminated and episode.seed == 4
    with pytest.raises(ValueError):
        episode.rewards[0] = 1.0  # an episode is data: read-only
    entry = by_value(episode)
    rebuilt = by_tag(entry.tag).from_plain(*entry.to_plain(episode))
    np.testing.assert_array_equal(rebuilt.observations, episode.observations)


def test_rollout_and_episode_errors():
    env = make("franka/reach", seed=0)
    with pytest.raises(ValueError, match=r"shape \(7,\).*got shape \(3,\)"):
        rollout(env, lambda x: np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        rollout(env, lambda x: np.full(7, np.nan))
    with pytest.raises(ValueError, match="max_steps"):
        rollout(env, lambda x: np.zeros(7), max_steps=0)
    with pytest.raises(ValueError, match="needs 2 actions and 3 observations"):
        Episode(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros(2))


def test_policies():
    assert parameter_shape("linear", 17, 7) == (7, 18)  # [W | b]
    assert parameter_shape("fourier", 17, 7, features=32) == (7, 33)
    rng = np.random.default_rng(0)
    weights, bias, x = rng.normal(size=(7, 17)), rng.normal(size=7), rng.normal(size=17)
    theta = np.column_stack([weights, bias])
    mean, std = rng.normal(size=17), rng.uniform(0.5, 2, 17)
    linear = make_policy("linear", theta.ravel(), 17, 7, mean=mean, std=std)
    np.testing.assert_allclose(linear(x), weights @ ((x - mean) / std) + bias)
    theta = rng.normal(size=(7, 33))
    fourier = make_policy("fourier", theta, 17, 7, features=32, feature_seed=3)
    again = make_policy("fourier", theta, 17, 7, features=32, feature_seed=3)
    np.testing.assert_array_equal(fourier(x), again(x))  # the same features in any process
    phi = fourier.features(x)
    np.testing.assert_allclose(fourier(x), theta[:, :32] @ phi + theta[:, 32])
    # E‖φ‖² = 1 for √(2/D) cos features; 0.5 and 1.5 bound D = 32 draws (measured 1.01)
    assert phi.shape == (32,) and 0.5 < phi @ phi < 1.5
    with pytest.raises(ValueError, match="valid kinds: linear, fourier"):
        make_policy("tabular", theta, 17, 7)
    with pytest.raises(ValueError, match=r"shape \(7, 18\).*got shape \(17, 7\)"):
        make_policy("linear", weights.T, 17, 7)
    with pytest.raises(ValueError, match="std must be positive"):
        make_policy("linear", np.zeros((7, 18)), 17, 7, std=np.zeros(17))


@pytest.mark.parametrize(
    ("name", "kind"), [("franka/reach", "linear"), ("quadruped/walk", "fourier")]
)
def test_parallel_rollouts_equal_the_serial_ones(name, kind):
    n, m, _ = SPECS[name]
    options = {"features": 16} if kind == "fourier" else {}
    shape = parameter_shape(kind, n, m, **options)
    # small random policies: the quadruped falls on some seeds and not on others
    params = np.random.default_rng(1).normal(0.0, 0.15, (4, *shape))
    seeds = [3, 3, 5, 9]
    mean = np.random.default_rng(2).normal(0.0, 0.1, n)
    std = np.full(n, 2.0)
    env = make(name, seed=0)
    serial = [
        rollout(env, make_policy(kind, w, n, m, mean=mean, std=std, **options), seed=s)
        for w, s in zip(params, seeds, strict=True)
    ]
    with ParallelRollouts(name, workers=2, policy=kind, policy_options=options) as pool:
        assert pool.parameter_shape == shape
        returns = pool.returns(params, seeds, mean=mean, std=std)
        episodes = pool.evaluate(params.reshape(4, -1), seeds, mean=mean, std=std)
        assert pool.steps_taken == 2 * sum(e.length for e in serial)
    np.testing.assert_array_equal(returns, [e.total_return for e in serial])
    for mine, theirs in zip(episodes, serial, strict=True):
        np.testing.assert_array_equal(mine.observations, theirs.observations)
        np.testing.assert_array_equal(mine.actions, theirs.actions)
    local = ParallelRollouts(name, workers=0, policy=kind, policy_options=options)
    np.testing.assert_array_equal(local.returns(params, seeds, mean=mean, std=std), returns)
    local.close()
    with pytest.raises(RuntimeError, match="closed"):
        local.returns(params, seeds)


def test_parallel_rollouts_errors():
    with pytest.raises(ValueError, match="valid names"):
        ParallelRollouts("franka/push", workers=0)
    with pytest.raises(ValueError, match="valid kinds"):
        ParallelRollouts("franka/reach", workers=0, policy="tabular")
    with pytest.raises(ValueError, match="workers"):
        ParallelRollouts("franka/reach", workers=-1)
    pool = ParallelRollouts("franka/reach", workers=0)
    with pytest.raises(ValueError, match=r"\(K, 7, 18\).*params\[None\]"):
        pool.returns(np.zeros((7, 18)), seeds=0)
    with pytest.raises(ValueError, match="one seed per candidate"):
        pool.returns(np.zeros((3, 7, 18)), seeds=[0, 1])
    with pytest.raises(ValueError, match=r"mean must have shape \(17,\)"):
        pool.returns(np.zeros((1, 7, 18)), seeds=0, mean=np.zeros(5))
    assert pool.returns(np.zeros((2, 7, 18)), seeds=0).shape == (2,)

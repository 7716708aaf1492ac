"""Quadruped walk: the ANYmal-like quadruped tracks a forward velocity command without falling.

A :class:`WalkPhysics` (a ``dm_control.mujoco.Physics`` of the lab's quadruped with position
servos on flat ground, :mod:`labkit.robots.quadruped`) and a :class:`Walk` task, put
together by :func:`walk` into a ``dm_control.rl.control.Environment``.

The MDP, one control step every ``control_timestep`` = Δt seconds (default 0.02 s: 50 Hz,
10 physics steps of 2 ms):

* **action** a (12,): a residual on the stand pose q* (:data:`~labkit.robots.quadruped.STAND_POSE`),
  each within ±0.5 rad; the servos aim at ``q* + a`` (kp = 150 N·m/rad, kv = 4 N·m·s/rad);
* **observation**: ``joint_angles`` (12), ``joint_velocities`` (12), ``torso_height`` (1, m),
  ``torso_orientation`` (3: the world's up axis in base axes, (0, 0, 1) when level),
  ``torso_velocity`` (3, m/s) and ``torso_angular_velocity`` (3, rad/s), both in base axes,
  and, with ``gait_clock``, ``gait_clock`` = (sin 2πft, cos 2πft) at f = 1.5 Hz: a rhythm
  that a linear policy can turn into periodic leg targets (a linear feedback of the state
  alone tends to settle at a standstill of the closed loop);
* **reward** r = min(vₓ, v_cmd) − 0.01 ‖a‖² − 50 [fallen], vₓ the forward (world x) velocity
  of the base after the step: a walk at the command earns 1 per step at v_cmd = 1 m/s;
  going faster earns nothing more, going backwards is paid for, and a fall costs 50 once;
* **termination**: a fall (base below 0.3 m, or tilted more than 60°) ends the episode with
  discount 0; otherwise it lasts ``time_limit`` seconds (default 10 s: 500 steps);
* each episode starts at the ``stand`` keyframe with a uniform ±0.05 rad on every joint.

Why a fall penalty: without it a step of standing still earns about 0 and an episode that
ends early loses nothing, so "fall forward at once" is a fine policy (the failure mode to
show with ``fall_penalty=0``). The terms are those of an ARS prototype that walked (first
0.5 m/s after ~13M physics steps), on a box-base quadruped with softer servos (kp = 80,
kv = 2) and 5 ms physics steps; this model's servos are stiffer (kp = 150, kv = 4).
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from labkit.robots.quadruped import JOINT_NAMES, STAND_POSE
from labkit.robots.scenes import scene_spec

__all__ = [
    "ACTION_COST",
    "COMMAND",
    "CONTROL_TIMESTEP",
    "DIVE",
    "FALL_HEIGHT",
    "FALL_PENALTY",
    "FALL_UPRIGHT",
    "GAIT_FREQUENCY",
    "MAX_RESIDUAL",
    "TIME_LIMIT",
    "Walk",
    "WalkPhysics",
    "walk",
]

#: seconds per control step (50 Hz, 10 physics steps of the model's 2 ms): one environment
#: step costs about 0.11 ms on one core here (7.7k–8.9k steps/s; the 10 mj_step alone run at
#: 12.7k steps/s, so the simulation is ~70 % of it and the task's Python ~30 %, measured)
CONTROL_TIMESTEP = 0.02
#: seconds per episode (500 control steps); the benchmark asks for 0.5 m/s over 10 s
TIME_LIMIT = 10.0
#: bound (rad) of every residual joint target around the stand pose
MAX_RESIDUAL = 0.5
#: forward speed command (m/s): the reward stops growing above it
COMMAND = 1.0
#: weight of the action cost 0.01 ‖a‖² (at most 0.03 per step with |a_i| ≤ 0.5)
ACTION_COST = 0.01
#: reward paid once when the robot falls
FALL_PENALTY = 50.0
#: the base is fallen below this height (m). It stands at 0.586 m; the deepest crouch the
#: residuals allow (HFE and KFE 0.5 rad more bent on every leg) holds it at 0.48 m, and a
#: limp robot (servos off) passes 0.3 m after 0.54 s (measured)
FALL_HEIGHT = 0.3
#: ... or when the cosine of its tilt drops below this (60°)
FALL_UPRIGHT = 0.5
#: frequency (Hz) of the gait clock, that of the prototype's trot
GAIT_FREQUENCY = 1.5
#: half-width (rad) of the uniform noise on the stand pose at the start of an episode
START_NOISE = 0.05
#: a fixed residual that tips the robot onto its nose: the front hips (HFE) +0.5 rad and knees
#: (KFE) −0.5 rad, the hind hips +0.5 rad. From seed 0 it falls after 0.58 s, the base 0.5 m
#: forward, and the episode earns +24 without the fall penalty, −26 with it (measured): the
#: failure mode a reward without the penalty teaches
DIVE = np.array([0, 0.5, -0.5, 0, 0.5, -0.5, 0, 0.5, 0, 0, 0.5, 0])


def _model_xml() -> str:
    """The MJCF of the quadruped (position servos) on flat ground."""
    return scene_spec("quadruped", "flat").to_xml()


class WalkPhysics(mujoco.Physics):
    """The quadruped's physics with the quantities of the walk task (base = the trunk)."""

    def _base_rotation(self) -> np.ndarray:
        # the body id, looked up once: named indexing (physics.named.data.xmat["base"]) cost
        # 12 % of an environment step (profiled)
        base = self.__dict__.get("_base_id")
        if base is None:
            base = self.__dict__["_base_id"] = self.model.name2id("base", "body")
        return self.data.xmat[base].reshape(3, 3)

    def joint_angles(self) -> np.ndarray:
        """The 12 joint angles (rad), leg by leg (LF, RF, LH, RH), HAA, HFE, KFE within a leg."""
        return self.data.qpos[7:].copy()

    def joint_velocities(self) -> np.ndarray:
        """The 12 joint velocities (rad/s), in the order of :meth:`joint_angles`."""
        return self.data.qvel[6:].copy()

    def torso_height(self) -> float:
        """Height (m) of the base centre above the ground (0.586 m standing)."""
        return float(self.data.qpos[2])

    def torso_upright(self) -> float:
        """Cosine of the base tilt: 1 level, 0 on its side, < 0 upside down."""
        return float(self._base_rotation()[2, 2])

    def torso_orientation(self) -> np.ndarray:
        """The world's up axis in base axes (3,), Rᵀ e_z: (0, 0, 1) when level."""
        return self._base_rotation()[2].copy()

    def forward_velocity(self) -> float:
        """Velocity (m/s) of the base centre along the world x axis (the start heading)."""
        return float(self.data.qvel[0])

    def torso_velocity(self) -> np.ndarray:
        """Linear velocity (3,) of the base centre in base axes (m/s)."""
        return self._base_rotation().T @ self.data.qvel[:3]

    def torso_angular_velocity(self) -> np.ndarray:
        """Angular velocity (3,) of the base in base axes (rad/s), as the free joint stores it."""
        return self.data.qvel[3:6].copy()

    def fallen(self) -> bool:
        """Whether the base is below :data:`FALL_HEIGHT` or tilted past :data:`FALL_UPRIGHT`."""
        return self.torso_height() < FALL_HEIGHT or self.torso_upright() < FALL_UPRIGHT


class Walk(base.Task):
    """Walk forward at a commanded speed without falling (see the module docstring for the MDP)."""

    def __init__(
        self,
        command: float = COMMAND,
        gait_clock: bool = True,
        fall_penalty: float = FALL_PENALTY,
        action_cost: float = ACTION_COST,
        random=None,
    ):
        """``random``: a seed, a ``numpy.random.RandomState`` or None (dm_control's convention)."""
        for name, value in (
            ("command", command),
            ("fall_penalty", fall_penalty),
            ("action_cost", action_cost),
        ):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.command = float(command)
        self.gait_clock = bool(gait_clock)
        self.fall_penalty = float(fall_penalty)
        self.action_cost = float(action_cost)
        self._action = np.zeros(12)
        super().__init__(random=random)

    def initialize_episode(self, physics: WalkPhysics) -> None:
        """The ``stand`` keyframe, U(−0.05, 0.05) rad on every joint, servos at the stand pose."""
        model = physics.model
        key = model.name2id("stand", "key")
        physics.data.qpos[:] = model.key_qpos[key]
        physics.data.qpos[7:] += self.random.uniform(-START_NOISE, START_NOISE, 12)
        physics.data.qvel[:] = 0
        physics.data.ctrl[:] = STAND_POSE
        self._action = np.zeros(12)
        super().initialize_episode(physics)

    def action_spec(self, physics: WalkPhysics) -> specs.BoundedArray:
        """Twelve residual joint targets (rad) within ±:data:`MAX_RESIDUAL`, in actuator order."""
        return specs.BoundedArray(
            shape=(12,),
            dtype=float,
            minimum=np.full(12, -MAX_RESIDUAL),
            maximum=np.full(12, MAX_RESIDUAL),
            name="residual_joint_targets",
        )

    def before_step(self, action, physics: WalkPhysics) -> None:
        """Aim the servos at the stand pose plus the (clipped) residual."""
        residual = np.asarray(action, dtype=float)
        if residual.shape != (12,):
            raise ValueError(
                f"the action must be 12 residual joint targets ({', '.join(JOINT_NAMES)}), "
                f"got shape {residual.shape}"
            )
        if not np.all(np.isfinite(residual)):
            raise ValueError(f"the action must be finite, got {residual}")
        self._action = np.clip(residual, -MAX_RESIDUAL, MAX_RESIDUAL)
        physics.data.ctrl[:] = STAND_POSE + self._action

    def get_observation(self, physics: WalkPhysics) -> collections.OrderedDict:
        """The observation of the module docstring (34 numbers, 36 with the gait clock)."""
        observation = collections.OrderedDict()
        observation["joint_angles"] = physics.joint_angles()
        observation["joint_velocities"] = physics.joint_velocities()
        observation["torso_height"] = np.array([physics.torso_height()])
        observation["torso_orientation"] = physics.torso_orientation()
        observation["torso_velocity"] = physics.torso_velocity()
        observation["torso_angular_velocity"] = physics.torso_angular_velocity()
        if self.gait_clock:
            phase = 2 * np.pi * GAIT_FREQUENCY * physics.time()
            observation["gait_clock"] = np.array([np.sin(phase), np.cos(phase)])
        return observation

    def get_reward(self, physics: WalkPhysics) -> float:
        """r = min(vₓ, v_cmd) − c ‖a‖² − P [fallen] (c = ``action_cost``, P = ``fall_penalty``)."""
        reward = min(physics.forward_velocity(), self.command)
        reward -= self.action_cost * float(self._action @ self._action)
        if physics.fallen():
            reward -= self.fall_penalty
        return reward

    def get_termination(self, physics: WalkPhysics) -> float | None:
        """Discount 0 (the end) after a fall, else None (go on)."""
        return 0.0 if physics.fallen() else None


def walk(
    time_limit: float = TIME_LIMIT,
    control_timestep: float = CONTROL_TIMESTEP,
    command: float = COMMAND,
    gait_clock: bool = True,
    fall_penalty: float = FALL_PENALTY,
    action_cost: float = ACTION_COST,
    random=None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """The quadruped walk environment (the signature of the suite's task functions, plus the
    task's terms)."""
    physics = WalkPhysics.from_xml_string(_model_xml())
    task = Walk(
        command=command,
        gait_clock=gait_clock,
        fall_penalty=fall_penalty,
        action_cost=action_cost,
        random=random,
    )
    return control.Environment(
        physics,
        task,
        time_limit=time_limit,
        control_timestep=control_timestep,
        **(environment_kwargs or {}),
    )

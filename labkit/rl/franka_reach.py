"""Franka reach: bring the hand (the ``ee`` site) to a random target, in dm_control's conventions.

A :class:`ReachPhysics` (a ``dm_control.mujoco.Physics`` of the lab's Franka with position
servos on an empty floor, plus a ``target`` site) and a :class:`Reach` task (a
``dm_control.suite.base.Task``), put together by :func:`reach` into a
``dm_control.rl.control.Environment``, as the suite's own domains are.

The MDP, one control step every ``control_timestep`` = Δt seconds (default 0.05 s, 50 physics
steps of 1 ms):

* **state** seen by the policy: the 7 joint angles q, the 7 joint velocities q̇ and the vector
  from the hand to the target, ``to_target = p_target − p_ee`` (3, world frame, metres);
* **action** a (7,): joint velocities in rad/s, each within ±:data:`MAX_JOINT_SPEED`;
* **reward** r = −‖p_target − p_ee‖ after the step, in metres: 0 on the target, −0.3 when
  the hand is 30 cm away, so the return is minus the distance summed over the episode;
* an episode lasts ``time_limit`` seconds (default 3 s: 60 steps) and never ends early;
* each episode draws the target uniformly in :data:`TARGET_BOX` (in front of the robot,
  every point reachable) and starts at the ``home`` pose plus a uniform ±0.1 rad per joint.

Why joint velocities on position servos: the model's servos (kp = 2000–4500 N·m/rad) hold the
arm against gravity on their own, so an action of zero keeps the arm still and a student's
policy never has to learn gravity compensation (the servos sag by τ_g / kp, up to 0.006 rad
at the start pose, which the policy's feedback on ``to_target`` takes out). The velocity is
integrated into the servo reference, ``r ← clip(r + a Δt, joint limits)``, and the
reference is sent ahead by the servo's lag, ``ctrl = r + (kv / kp) a`` (a servo
τ = kp (ctrl − q) − kv q̇ trails a moving reference by (kv / kp) q̇; the same feed-forward
as :func:`labkit.reactive.simulate`).
The reference is the task's memory between steps; while the arm moves freely it stays
within about a Δt / 2 of q (0.012 rad at 0.5 rad/s, measured), so q and q̇ describe the
state well enough for a policy.
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from labkit.robots.arm import JOINT_NAMES
from labkit.robots.scenes import scene_spec

__all__ = [
    "CONTROL_TIMESTEP",
    "MAX_JOINT_SPEED",
    "TARGET_BOX",
    "TIME_LIMIT",
    "Reach",
    "ReachPhysics",
    "reach",
]

#: seconds per control step: 50 physics steps of the model's 1 ms. One step of the
#: environment then costs about 0.29 ms on one core here (3.4k steps/s; the 50 mj_step alone
#: run at 3.8k steps/s, i.e. ~190k mj_step/s: the simulation is 90 % of it, measured)
CONTROL_TIMESTEP = 0.05
#: seconds per episode (60 control steps): a target 0.4 m away is reached at about 0.5 m/s
TIME_LIMIT = 3.0
#: bound (rad/s) of every joint velocity in the action; the real arm allows 2.175–2.61 rad/s
MAX_JOINT_SPEED = 1.0
#: (lower corner, upper corner) of the box the targets are drawn from, metres, world frame.
#: The hand starts near (0.31, 0, 0.49); all 8 corners are reached by
#: labkit.robots.ik.inverse_kinematics to 1e-6 m without a collision (tests/test_rl_environments.py)
TARGET_BOX = (np.array([0.30, -0.25, 0.20]), np.array([0.60, 0.25, 0.60]))
#: half-width (rad) of the uniform noise on the home pose at the start of an episode
START_NOISE = 0.1
#: radius (m) of the target sphere drawn in videos (a site: it collides with nothing)
TARGET_RADIUS = 0.02

_ARM = slice(0, 7)  # the arm joints come first in qpos and qvel, the fingers after them
_FINGERS_OPEN = 0.04


def _model_xml() -> str:
    """The MJCF of the Franka (position servos) on the empty floor, with a ``target`` site."""
    spec = scene_spec("franka", "empty")
    spec.worldbody.add_site(
        name="target",
        pos=TARGET_BOX[0],
        size=[TARGET_RADIUS, 0, 0],
        rgba=[0.2, 0.8, 0.3, 0.7],
    )
    return spec.to_xml()


class ReachPhysics(mujoco.Physics):
    """The Franka's physics with the quantities of the reach task (metres, world frame)."""

    def joint_angles(self) -> np.ndarray:
        """The 7 arm joint angles q (rad), ``joint1`` to ``joint7``."""
        return self.data.qpos[_ARM].copy()

    def joint_velocities(self) -> np.ndarray:
        """The 7 arm joint velocities q̇ (rad/s)."""
        return self.data.qvel[_ARM].copy()

    def ee_position(self) -> np.ndarray:
        """Position (3,) of the ``ee`` site (between the fingertips)."""
        return self.named.data.site_xpos["ee"].copy()

    def target_position(self) -> np.ndarray:
        """Position (3,) of the target of this episode."""
        return self.named.model.site_pos["target"].copy()

    def ee_to_target(self) -> np.ndarray:
        """``p_target − p_ee`` (3,): where the hand must go."""
        return self.target_position() - self.ee_position()

    def distance(self) -> float:
        """‖p_target − p_ee‖ in metres."""
        return float(np.linalg.norm(self.ee_to_target()))


class Reach(base.Task):
    """Reach a random target with the hand (see the module docstring for the MDP)."""

    def __init__(
        self,
        control_timestep: float = CONTROL_TIMESTEP,
        target_box: tuple[np.ndarray, np.ndarray] = TARGET_BOX,
        random=None,
    ):
        """``random``: a seed, a ``numpy.random.RandomState`` or None (dm_control's convention)."""
        if not np.isfinite(control_timestep) or control_timestep <= 0:
            raise ValueError(
                f"control_timestep must be a positive time in s, got {control_timestep}"
            )
        lower, upper = (np.asarray(corner, dtype=float) for corner in target_box)
        if lower.shape != (3,) or upper.shape != (3,) or not np.all(lower <= upper):
            raise ValueError(
                "target_box must be (lower corner, upper corner), two 3-vectors, lower <= upper; "
                f"got {target_box!r}"
            )
        self._dt = float(control_timestep)
        self._box = (lower, upper)
        self._reference = np.zeros(7)
        super().__init__(random=random)

    def initialize_episode(self, physics: ReachPhysics) -> None:
        """Draw the target in the box, then the start: ``home`` + U(−0.1, 0.1) rad per joint."""
        physics.named.model.site_pos["target"] = self.random.uniform(*self._box)
        model = physics.model
        home = model.key_qpos[model.name2id("home", "key")]
        lower, upper = model.jnt_range[_ARM].T
        q0 = np.clip(home[_ARM] + self.random.uniform(-START_NOISE, START_NOISE, 7), lower, upper)
        physics.data.qpos[_ARM] = q0
        physics.data.qpos[7:] = home[7:]
        physics.data.qvel[:] = 0
        self._reference = q0.copy()
        physics.data.ctrl[:7] = q0
        physics.data.ctrl[7] = _FINGERS_OPEN
        super().initialize_episode(physics)

    def action_spec(self, physics: ReachPhysics) -> specs.BoundedArray:
        """Seven joint velocities (rad/s) within ±:data:`MAX_JOINT_SPEED`."""
        return specs.BoundedArray(
            shape=(7,),
            dtype=float,
            minimum=np.full(7, -MAX_JOINT_SPEED),
            maximum=np.full(7, MAX_JOINT_SPEED),
            name="joint_velocities",
        )

    def before_step(self, action, physics: ReachPhysics) -> None:
        """Integrate the velocities into the servo reference (clipped to the bounds and limits)."""
        velocity = np.asarray(action, dtype=float)
        if velocity.shape != (7,):
            raise ValueError(
                f"the action must be 7 joint velocities ({', '.join(JOINT_NAMES)}), "
                f"got shape {velocity.shape}"
            )
        if not np.all(np.isfinite(velocity)):
            raise ValueError(f"the action must be finite, got {velocity}")
        velocity = np.clip(velocity, -MAX_JOINT_SPEED, MAX_JOINT_SPEED)
        model = physics.model
        lower, upper = model.jnt_range[_ARM].T
        self._reference = np.clip(self._reference + velocity * self._dt, lower, upper)
        # servo lag kv / kp: biasprm[2] = -kv, gainprm[0] = kp for a position actuator
        lag = -model.actuator_biasprm[:7, 2] / model.actuator_gainprm[:7, 0]
        physics.data.ctrl[:7] = self._reference + lag * velocity

    def get_observation(self, physics: ReachPhysics) -> collections.OrderedDict:
        """``joint_angles`` (7), ``joint_velocities`` (7), ``to_target`` = p_target − p_ee (3)."""
        observation = collections.OrderedDict()
        observation["joint_angles"] = physics.joint_angles()
        observation["joint_velocities"] = physics.joint_velocities()
        observation["to_target"] = physics.ee_to_target()
        return observation

    def get_reward(self, physics: ReachPhysics) -> float:
        """r = −‖p_target − p_ee‖ (m): 0 on the target, more negative farther away."""
        return -physics.distance()


def reach(
    time_limit: float = TIME_LIMIT,
    control_timestep: float = CONTROL_TIMESTEP,
    random=None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """The Franka reach environment (the signature of the suite's task functions)."""
    physics = ReachPhysics.from_xml_string(_model_xml())
    task = Reach(control_timestep=control_timestep, random=random)
    return control.Environment(
        physics,
        task,
        time_limit=time_limit,
        control_timestep=control_timestep,
        **(environment_kwargs or {}),
    )

"""The Franka reaching task of notebook 04: expert rollouts for behaviour cloning and DAgger.

The arm starts near a nominal pose with its hand on one side of a ball on the table and must
bring its hand (the ``ee`` site) within 2 cm of a goal on the other side, without touching
anything. A policy maps an observation ``o = [q, x(q), g − x(q)]`` (13 numbers: the joint
angles, the hand position, the vector from the hand to the goal) to joint velocities.

Kinematic simulation, no dynamics: every control period ``dt`` the executed joint velocities
``a`` (clipped to the Franka's velocity limits) are integrated,

    q ← clip(q + a · dt, q_min, q_max),

and nothing else moves. Imitation learning is about which states the learner visits, and a
kinematic step (one ``mj_kinematics``) makes a whole BC + DAgger experiment take seconds; the
servo dynamics of notebook 02 would only blur the drift the notebook measures.

The expert (:meth:`ReachingTask.expert`) is a scripted controller that knows the ball:

* a hand velocity toward the goal, ``v = k (g − x)`` capped at ``speed`` m/s;
* bent around the ball by the modulation of Khansari-Zadeh and Billard (2012),
  ``ṽ = λ_n (nᵀv) n + λ_t (v − (nᵀv) n)`` with ``λ_n = 1 − 1/Γ``, ``λ_t = 1 + 1/Γ``,
  ``Γ = (‖x − c‖ / R)²`` (``n`` the unit vector from the ball's centre ``c``, ``R`` its radius
  plus a margin for the hand), applied while the hand approaches the ball (``nᵀv < 0``),
  plus an upward tangential push ``−(1/Γ)(nᵀv)(e_z − n_z n)`` so that the hand goes over the
  ball (the links above it then clear the ball too) rather than stopping on the saddle
  behind it;
* mapped to the joints by damped least squares on the hand's (3, 7) Jacobian, with a posture
  term toward the nominal pose in its null space, ``a = J⁺ṽ + (I − J⁺J) k_p (q_nom − q)``,
  scaled down as a whole to the velocity limits.

It depends only on ``(q, g)``, so it can label any state the learner visits (DAgger's query).

A rollout succeeds when the hand ends within ``tolerance`` (2 cm) of the goal and the arm
touched nothing at any visited configuration (MuJoCo's contacts: the ball, the table, itself).
A colliding rollout goes on (the kinematic arm passes through), so that every rollout has
``horizon`` steps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from labkit.robots.arm import FrankaArm, load_arm
from labkit.robots.ik import inverse_kinematics
from labkit.robots.scenes import SCENES, Sphere
from labkit.validation import as_configuration, positive, whole

__all__ = [
    "OBSERVATION_SIZE",
    "Evaluation",
    "Policy",
    "ReachingTask",
    "Rollout",
    "evaluate",
    "expert_dataset",
    "rollout",
]

#: ``o = [q (7), hand position (3), goal − hand (3)]``
OBSERVATION_SIZE = 13

_UP = np.array([0.0, 0.0, 1.0])

#: a policy maps an observation (13,) to joint velocities (7,) in rad/s
Policy = Callable[[np.ndarray], np.ndarray]


def _generator(rng, what: str = "rng") -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"{what} must be a numpy Generator (np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    return rng


@dataclass(frozen=True)
class ReachingTask:
    """The reaching task (see the module docstring); every field has the notebook's default.

    ``ball`` is added to ``scene``; the arm starts at ``nominal_hand``'s inverse kinematics
    plus Gaussian noise of ``start_noise`` rad per joint; goals are uniform in the box
    ``goal_low``–``goal_high`` (m). ``gain`` (1/s), ``speed`` (m/s), ``margin`` (m, added to
    the ball's radius for the hand) and ``posture_gain`` (1/s) shape the expert.
    """

    scene: str = "table"
    ball: Sphere = Sphere(pos=(0.5, 0.0, 0.36), radius=0.09, name="ball")
    dt: float = 0.05
    # the expert is within 2 cm of the goal by step 49 at worst (700 episodes, seeds 0-2)
    horizon: int = 60
    tolerance: float = 0.02
    nominal_hand: tuple[float, float, float] = (0.45, -0.3, 0.42)
    start_noise: float = 0.1
    goal_low: tuple[float, float, float] = (0.4, 0.2, 0.34)
    goal_high: tuple[float, float, float] = (0.6, 0.35, 0.48)
    gain: float = 3.0
    speed: float = 0.35
    # 0.07: the expert touched nothing in 700 of 700 episodes (the arm at least 26 mm from
    # the ball in the 20 measured); at 0.06, 2 of 150 episodes touch it
    margin: float = 0.07
    posture_gain: float = 1.0
    damping: float = 0.02
    # built in __post_init__
    arm: FrankaArm = field(init=False, repr=False, compare=False)
    nominal: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.scene, str) or self.scene not in SCENES["franka"]:
            raise ValueError(
                f"unknown scene {self.scene!r}; valid scenes: {', '.join(SCENES['franka'])}"
            )
        if not isinstance(self.ball, Sphere):
            raise TypeError(f"ball must be a labkit.Sphere, got {type(self.ball).__name__}")
        for name in ("dt", "tolerance", "gain", "speed", "posture_gain", "damping"):
            positive(getattr(self, name), f"ReachingTask.{name}")
        for name in ("start_noise", "margin"):
            positive(getattr(self, name), f"ReachingTask.{name}", zero=True)
        whole(self.horizon, "ReachingTask.horizon (steps)")
        for name in ("nominal_hand", "goal_low", "goal_high"):
            object.__setattr__(
                self, name, tuple(as_configuration(getattr(self, name), 3, f"ReachingTask.{name}"))
            )
        if not np.all(np.less_equal(self.goal_low, self.goal_high)):
            raise ValueError(
                f"ReachingTask.goal_low {self.goal_low} must be ≤ goal_high {self.goal_high}"
            )
        name = self.ball.name or "ball"
        arm = load_arm(self.scene, [Sphere(self.ball.pos, self.ball.radius, name=name)])
        object.__setattr__(self, "arm", arm)
        object.__setattr__(self, "nominal", inverse_kinematics(arm, self.nominal_hand))
        object.__setattr__(self, "_centre", as_configuration(self.ball.pos, 3, "ball.pos"))
        object.__setattr__(self, "_radius", float(self.ball.radius) + float(self.margin))
        # A private MjData and views into it: one mj_kinematics per visited state serves the
        # observation, the collision check and (with mj_comPos) the expert's Jacobian.
        data = mujoco.MjData(arm.model)
        data.qpos[:] = arm.data.qpos
        object.__setattr__(self, "_data", data)
        object.__setattr__(self, "_qpos", data.qpos[arm._qslice])
        object.__setattr__(self, "_hand", data.site_xpos[arm.ee_site])
        jacp = np.zeros((3, arm.model.nv))
        object.__setattr__(self, "_jacp", jacp)
        object.__setattr__(self, "_jac", jacp[:, int(arm.dof_adr[0]) : int(arm.dof_adr[0]) + 7])
        object.__setattr__(self, "_damp", self.damping**2 * np.eye(3))

    def __reduce__(self):
        # Rebuilt from its fields: the private MjData and the views into it would otherwise
        # come back as copies detached from each other (the expert then reads a stale hand).
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.init}
        return (_rebuild_task, (fields,))

    # -------------------------------------------------------------- properties
    @property
    def lower(self) -> np.ndarray:
        """The joint lower limits (7,) in rad."""
        return self.arm.lower

    @property
    def upper(self) -> np.ndarray:
        """The joint upper limits (7,) in rad."""
        return self.arm.upper

    @property
    def velocity_limits(self) -> np.ndarray:
        """The joint velocity limits (7,) in rad/s; actions are clipped to ± these."""
        return self.arm.velocity_limits

    # ------------------------------------------------------------- kinematics
    def _place(self, q: np.ndarray) -> np.ndarray:
        """Put the private data at ``q`` (kinematics only); the hand position, a view."""
        self._qpos[:] = q
        mujoco.mj_kinematics(self.arm.model, self._data)
        return self._hand

    def _colliding(self) -> bool:
        """Whether the placed configuration touches or penetrates anything (the arm's rule)."""
        mujoco.mj_collision(self.arm.model, self._data)
        return self.arm._penetrating(self._data)

    def hand(self, q) -> np.ndarray:
        """The hand (``ee`` site) position (3,) at ``q``."""
        return self._place(self.arm.check_q(q)).copy()

    def in_collision(self, q) -> bool:
        """Whether the arm at ``q`` touches the ball, the table, the floor or itself."""
        self._place(self.arm.check_q(q))
        return self._colliding()

    def step(self, q, action) -> np.ndarray:
        """The next configuration ``clip(q + clip(a, ±v_max) · dt, q_min, q_max)``."""
        q = self.arm.check_q(q)
        action = as_configuration(action, 7, "action")
        return self._step(q, action)

    def _step(self, q: np.ndarray, action: np.ndarray) -> np.ndarray:
        limit = self.arm.velocity_limits
        return np.clip(q + np.clip(action, -limit, limit) * self.dt, self.lower, self.upper)

    # ---------------------------------------------------------------- episodes
    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """A start configuration ``q0`` (7,) and a goal (3,): ``nominal`` plus Gaussian noise
        (clipped to the joint limits), drawn again while it touches anything or puts the hand
        within the expert's radius of the ball, and a point uniform in the goal box."""
        rng = _generator(rng)
        for _ in range(1000):
            noise = self.start_noise * rng.standard_normal(7)
            q0 = np.clip(self.nominal + noise, self.lower, self.upper)
            offset = self._place(q0) - self._centre
            if offset @ offset > self._radius**2 and not self._colliding():
                break
        else:
            raise ValueError(
                "no start without contact within 1000 draws: lower start_noise or move "
                "nominal_hand away from the ball and the table"
            )
        goal = rng.uniform(self.goal_low, self.goal_high)
        return q0, goal

    def observation(self, q, goal) -> np.ndarray:
        """``[q, x(q), goal − x(q)]`` (13,)."""
        q = self.arm.check_q(q)
        goal = as_configuration(goal, 3, "goal")
        return self._observe(q, goal, self._place(q))

    @staticmethod
    def _observe(q: np.ndarray, goal: np.ndarray, hand: np.ndarray) -> np.ndarray:
        return np.concatenate([q, hand, goal - hand])

    def decode(self, observation) -> tuple[np.ndarray, np.ndarray]:
        """``(q, goal)`` back from an observation (13,): the expert needs no more."""
        observation = as_configuration(observation, OBSERVATION_SIZE, "observation")
        return observation[:7].copy(), observation[7:10] + observation[10:13]

    # ------------------------------------------------------------------ expert
    def expert(self, q, goal) -> np.ndarray:
        """The expert's joint velocities (7,) at ``q`` for ``goal`` (module docstring)."""
        q = self.arm.check_q(q)
        goal = as_configuration(goal, 3, "goal")
        return self._expert(q, goal, self._place(q))

    def expert_policy(self, observation) -> np.ndarray:
        """:meth:`expert` as a policy of the observation (13,): a :data:`Policy`."""
        q, goal = self.decode(observation)
        return self._expert(q, goal, self._place(q))

    def _expert(self, q: np.ndarray, goal: np.ndarray, hand: np.ndarray) -> np.ndarray:
        """The expert at the placed configuration ``q`` whose hand is at ``hand``."""
        v = self.gain * (goal - hand)
        norm = math.sqrt(v @ v)
        if norm > self.speed:
            v *= self.speed / norm
        offset = hand - self._centre
        distance = math.sqrt(offset @ offset)
        n = offset / distance
        approach = v @ n
        if approach < 0:  # modulate only while approaching the ball
            inv_gamma = min(1.0, (self._radius / distance) ** 2)
            tangential = v - approach * n
            up = _UP - n[2] * n  # not unit: the push fades over the top of the ball
            v = (1 - inv_gamma) * approach * n + (1 + inv_gamma) * tangential
            v -= inv_gamma * approach * up
        mujoco.mj_comPos(self.arm.model, self._data)
        mujoco.mj_jacSite(self.arm.model, self._data, self._jacp, None, self.arm.ee_site)
        jac = self._jac  # the arm's columns of _jacp (a view)
        posture = self.posture_gain * (self.nominal - q)
        # J⁺v + (I − J⁺J) p = p + J⁺(v − J p), J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹: one 3 × 3 solve
        action = posture + jac.T @ np.linalg.solve(jac @ jac.T + self._damp, v - jac @ posture)
        ratio = max((np.abs(action) / self.arm.velocity_limits).tolist())
        if ratio > 1:
            action /= ratio
        return action


def _rebuild_task(fields: dict) -> ReachingTask:
    return ReachingTask(**fields)


@dataclass(frozen=True)
class Rollout:
    """One episode of ``T`` steps: what was observed and executed, and the expert's labels.

    ``actions[t]`` is what was executed at step ``t`` (the policy's action plus the injected
    noise, clipped to the velocity limits); ``expert_actions[t]`` is what the expert would
    have done at ``observations[t]`` (DAgger's label). ``q`` and ``hand`` hold the ``T + 1``
    visited configurations and hand positions; ``final_error`` is ``‖goal − hand[T]‖``.
    """

    observations: np.ndarray  # (T, 13)
    actions: np.ndarray  # (T, 7)
    expert_actions: np.ndarray  # (T, 7)
    q: np.ndarray  # (T + 1, 7)
    hand: np.ndarray  # (T + 1, 3)
    goal: np.ndarray  # (3,)
    success: bool
    final_error: float
    collided: bool

    @property
    def errors(self) -> np.ndarray:
        """The hand's distance to the goal (T + 1,) at every visited state, m."""
        return np.linalg.norm(self.goal - self.hand, axis=1)


def rollout(
    task: ReachingTask,
    policy: Policy,
    q0,
    goal,
    *,
    expert_noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Rollout:
    """Run ``policy`` for ``task.horizon`` steps from ``q0`` toward ``goal``.

    At each step the executed action is ``policy(o) + ε``, ``ε ~ N(0, expert_noise² I)``
    rad/s (noise needs ``rng``), clipped to the velocity limits; the expert's label at the
    same state is recorded alongside. The task's expert is a policy like any other
    (``task.expert_policy``).
    """
    if not isinstance(task, ReachingTask):
        raise TypeError(f"task must be a ReachingTask, got {type(task).__name__}")
    if not callable(policy):
        raise TypeError(f"policy must be a function of the observation (13,), got {policy!r}")
    q = task.arm.check_q(q0, "q0")
    goal = as_configuration(goal, 3, "goal")
    if not (isinstance(expert_noise, int | float) and math.isfinite(expert_noise)):
        raise ValueError(f"expert_noise must be a number ≥ 0 (rad/s), got {expert_noise!r}")
    if expert_noise < 0:
        raise ValueError(f"expert_noise must be ≥ 0 (rad/s), got {expert_noise!r}")
    if expert_noise > 0:
        rng = _generator(rng, "rng (needed for expert_noise > 0)")
    horizon = task.horizon
    observations = np.empty((horizon, OBSERVATION_SIZE))
    actions = np.empty((horizon, 7))
    labels = np.empty((horizon, 7))
    qs = np.empty((horizon + 1, 7))
    hands = np.empty((horizon + 1, 3))
    is_expert = policy == task.expert_policy
    collided = False
    limit, lower, upper = task.velocity_limits, task.lower, task.upper
    for t in range(horizon + 1):
        hand = task._place(q)
        qs[t], hands[t] = q, hand
        collided = collided or task._colliding()
        if t == horizon:
            break
        observation = task._observe(q, goal, hand)
        label = task._expert(q, goal, hand)
        if is_expert:
            action = label.copy()
        else:
            action = np.asarray(policy(observation.copy()), dtype=float)
            if action.shape != (7,) or not np.all(np.isfinite(action)):
                raise ValueError(
                    f"the policy must return 7 finite joint velocities, got {action!r}"
                )
        if expert_noise > 0:
            action = action + expert_noise * rng.standard_normal(7)
        action = np.minimum(np.maximum(action, -limit), limit)
        observations[t], actions[t], labels[t] = observation, action, label
        q = np.minimum(np.maximum(q + action * task.dt, lower), upper)
    final_error = float(np.linalg.norm(goal - hands[-1]))
    return Rollout(
        observations=observations,
        actions=actions,
        expert_actions=labels,
        q=qs,
        hand=hands,
        goal=goal,
        success=bool(final_error <= task.tolerance and not collided),
        final_error=final_error,
        collided=bool(collided),
    )


def expert_dataset(
    task: ReachingTask, episodes: int, rng: np.random.Generator, noise: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Observations (N, 13) and the expert's actions (N, 7) of ``episodes`` expert rollouts
    (``N = episodes · horizon``), for behaviour cloning.

    With ``noise`` > 0 the executed actions are perturbed (``expert_noise``) and the labels
    stay the expert's clean actions at the states visited.
    """
    episodes = whole(episodes, "episodes")
    rng = _generator(rng)
    observations, actions = [], []
    for _ in range(episodes):
        q0, goal = task.sample(rng)
        run = rollout(task, task.expert_policy, q0, goal, expert_noise=noise, rng=rng)
        observations.append(run.observations)
        actions.append(run.expert_actions)
    return np.concatenate(observations), np.concatenate(actions)


@dataclass(frozen=True)
class Evaluation:
    """A policy's record over ``episodes`` sampled episodes."""

    success_rate: float
    mean_final_error: float  # m
    collision_rate: float
    episodes: int

    def __str__(self) -> str:
        return (
            f"success {self.success_rate:.0%}  final error {self.mean_final_error * 1000:.1f} mm  "
            f"collisions {self.collision_rate:.0%}  ({self.episodes} episodes)"
        )


def evaluate(
    task: ReachingTask, policy: Policy, episodes: int, rng: np.random.Generator
) -> Evaluation:
    """Success rate, mean final error and collision rate of ``policy`` over ``episodes``
    episodes sampled with ``rng`` (the same ``rng`` seed gives every policy the same ones)."""
    episodes = whole(episodes, "episodes")
    rng = _generator(rng)
    runs = [rollout(task, policy, *task.sample(rng)) for _ in range(episodes)]
    return Evaluation(
        success_rate=float(np.mean([r.success for r in runs])),
        mean_final_error=float(np.mean([r.final_error for r in runs])),
        collision_rate=float(np.mean([r.collided for r in runs])),
        episodes=episodes,
    )

"""Episodes as data, and one episode of a policy on one environment.

* :class:`Episode` — what one episode was: the flat observations x₀ … x_T, the actions
  a₀ … a_{T−1} applied, the rewards r₁ … r_T, whether the task ended it (a fall) and the seed
  it started from; its return is G = Σ_t r_t (undiscounted; discounting is the learner's).
* :func:`rollout` — run a policy (a function x ↦ a) on one environment for one episode.

Seeds make the episodes reproducible: an episode with seed s reseeds the task's
``RandomState`` with s before ``reset()`` (:func:`reseed`), so it starts from the same state
(and target) in any process, and the worker processes of :mod:`~labkit.rl.parallel` give
exactly the returns :func:`rollout` gives for the same parameters and seeds
(tests/test_rl_environments.py). One seed for all candidates of a batch compares them on the
same starts (common random numbers, as ARS's antithetic pairs want).

Why arrays: an episode crosses processes, from a rollout worker to the learner and from a
student's worker to the grader (a return type of :mod:`labkit.returns`), as three arrays, a
flag and a seed; it is rebuilt through its checks on the other side and is read-only there
as here.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import dm_env
import numpy as np

from labkit.returns import register_return_type
from labkit.validation import whole

__all__ = ["Episode", "flatten_observation", "observation_size", "reseed", "rollout"]


def flatten_observation(observation) -> np.ndarray:
    """One flat float vector: the arrays of a dm_env observation dict, concatenated in order."""
    if isinstance(observation, Mapping):
        return np.concatenate([np.asarray(v, dtype=float).ravel() for v in observation.values()])
    return np.asarray(observation, dtype=float).ravel()


def observation_size(env: dm_env.Environment) -> int:
    """Length of :func:`flatten_observation` of ``env``'s observations."""
    spec = env.observation_spec()
    parts = spec.values() if isinstance(spec, Mapping) else [spec]
    return int(sum(int(np.prod(part.shape)) for part in parts))


def reseed(env: dm_env.Environment, seed: int) -> None:
    """Reseed the task's ``RandomState`` (dm_control's ``env.task.random``) with ``seed``: the
    next ``reset()`` starts the episode that ``make(name, seed=seed).reset()`` starts."""
    seed = whole(seed, "seed", 0)
    random = getattr(getattr(env, "task", None), "random", None)
    if not isinstance(random, np.random.RandomState):
        raise TypeError(
            "reseed needs a dm_control environment whose task draws from env.task.random "
            f"(labkit.rl.make makes them), got {type(env).__name__}"
        )
    random.seed(int(seed))


@dataclass(frozen=True, eq=False)
class Episode:
    """One episode: ``observations`` (T + 1, n) flat, x₀ … x_T; ``actions`` (T, m) as applied
    (clipped to the action spec); ``rewards`` (T,), r_{t+1} after a_t; ``terminated``: the task
    ended it (discount 0, e.g. a fall), not the time limit or ``max_steps``; ``seed`` it
    started from (None: the environment's own random state)."""

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool = False
    seed: int | None = None

    def __post_init__(self):
        observations = np.asarray(self.observations, dtype=float)
        actions = np.asarray(self.actions, dtype=float)
        rewards = np.asarray(self.rewards, dtype=float)
        if rewards.ndim != 1 or actions.ndim != 2 or observations.ndim != 2:
            raise ValueError(
                "an Episode holds observations (T + 1, n), actions (T, m) and rewards (T,); got "
                f"shapes {observations.shape}, {actions.shape}, {rewards.shape}"
            )
        steps = len(rewards)
        if len(actions) != steps or len(observations) != steps + 1:
            raise ValueError(
                f"an Episode of {steps} rewards needs {steps} actions and {steps + 1} "
                f"observations, got {len(actions)} and {len(observations)}"
            )
        for name, array in (
            ("observations", observations),
            ("actions", actions),
            ("rewards", rewards),
        ):
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        object.__setattr__(self, "terminated", bool(self.terminated))

    def __reduce__(self):
        # rebuilt through __init__, so that an unpickled episode (from a worker) is checked
        # and read-only like any other
        return (
            Episode,
            (self.observations, self.actions, self.rewards, self.terminated, self.seed),
        )

    @property
    def length(self) -> int:
        """T, the number of steps."""
        return len(self.rewards)

    @property
    def total_return(self) -> float:
        """G = Σ_t r_t, the undiscounted return."""
        return float(self.rewards.sum())

    def __repr__(self) -> str:
        return (
            f"Episode(length={self.length}, total_return={self.total_return:.4g}, "
            f"terminated={self.terminated}, seed={self.seed})"
        )


def _episode_from_plain(observations, actions, rewards, terminated, seed) -> Episode:
    if not all(isinstance(a, np.ndarray) for a in (observations, actions, rewards)):
        raise TypeError("an Episode is three arrays (observations, actions, rewards)")
    if not isinstance(terminated, bool) or not (seed is None or isinstance(seed, int)):
        raise TypeError("an Episode's terminated is a bool and its seed an int or None")
    return Episode(observations, actions, rewards, terminated, seed)


register_return_type(
    Episode,
    "episode",
    lambda e: (e.observations, e.actions, e.rewards, e.terminated, e.seed),
    _episode_from_plain,
)


def rollout(
    env: dm_env.Environment,
    policy: Callable[[np.ndarray], np.ndarray],
    *,
    seed: int | None = None,
    max_steps: int | None = None,
) -> Episode:
    """Run ``policy`` for one episode of ``env`` and return it as an :class:`Episode`.

    ``policy(x)`` gets the flat observation x (n,) (:func:`flatten_observation`) and returns
    the action; it is clipped to the bounds of ``env.action_spec()`` (a policy may return any
    number). ``seed``: :func:`reseed` the task first. The episode ends when the environment
    says so (the time limit, or the task: ``terminated``) or after ``max_steps`` steps.
    """
    max_steps = None if max_steps is None else whole(max_steps, "max_steps (or None)")
    if seed is not None:
        reseed(env, seed)
    spec = env.action_spec()
    low = getattr(spec, "minimum", -np.inf)
    high = getattr(spec, "maximum", np.inf)
    timestep = env.reset()
    x = flatten_observation(timestep.observation)
    observations, actions, rewards = [x], [], []
    terminated = False
    while max_steps is None or len(rewards) < max_steps:
        raw = np.asarray(policy(x), dtype=float)
        if raw.shape != spec.shape:
            raise ValueError(
                f"the policy must return an action of shape {spec.shape} "
                f"({spec.name or 'the action spec'}), got shape {raw.shape}"
            )
        if not np.all(np.isfinite(raw)):
            raise ValueError(
                f"the policy returned a non-finite action {raw} at step {len(rewards)}"
            )
        action = np.clip(raw, low, high)
        timestep = env.step(action)
        x = flatten_observation(timestep.observation)
        observations.append(x)
        actions.append(action)
        rewards.append(float(timestep.reward))
        if timestep.last():
            terminated = timestep.discount == 0.0
            break
    m = spec.shape[0] if spec.shape else 1
    return Episode(
        np.array(observations),
        np.array(actions).reshape(len(actions), m),
        np.array(rewards),
        terminated,
        None if seed is None else int(seed),
    )

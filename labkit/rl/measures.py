"""What the benchmark asks of a trained policy, measured on seeded episodes (in this process).

* :func:`reach_distances` (:func:`final_distances` of given episodes) — ``"franka/reach"``: the distance (m) from the hand to the target
  at the end of each episode; the benchmark's target is < 2 cm on 95 % of the targets;
* :func:`walk_runs` — ``"quadruped/walk"``: how long each run lasted, how far the base went
  forward (world x) and whether it fell; the target is a mean forward speed ≥ 0.5 m/s over
  10 s without a fall, on every one of 20 runs.

Why not the return: the return mixes what is wanted with the shaping terms (the action cost,
the fall penalty, the cap of the walk reward at the command), so a benchmark states its
target in the task's own units and measures them here, the same way for the benchmark, the
notebook and the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.rl.environments import make
from labkit.rl.rollouts import observation_size, rollout
from labkit.rl.training import Training

__all__ = ["WalkRun", "final_distances", "reach_distances", "walk_runs"]


def _policy(training: Training, environment: str, env_options: dict):
    if not isinstance(training, Training):
        raise TypeError(f"training must be a Training, got {type(training).__name__}")
    if training.environment != environment:
        raise ValueError(
            f"this measure is for {environment!r}, got a {training.environment!r} policy"
        )
    env = make(environment, **env_options)
    return env, training.policy(observation_size(env), int(env.action_spec().shape[0]))


def final_distances(episodes) -> np.ndarray:
    """Final hand-to-target distances (m) of ``"franka/reach"`` episodes: the reward after the
    last step is −‖p_target − p_ee‖."""
    return np.array([-episode.rewards[-1] for episode in episodes])


def reach_distances(training: Training, seeds, **env_options) -> np.ndarray:
    """Final hand-to-target distances (m), one per seed, of a ``"franka/reach"`` policy."""
    env, policy = _policy(training, "franka/reach", env_options)
    return final_distances(rollout(env, policy, seed=int(s)) for s in seeds)


@dataclass(frozen=True)
class WalkRun:
    """One run of a walking policy: its ``seed``, ``duration`` (s, to the time limit or the
    fall), the forward ``distance`` of the base (m, world x) and whether it ``fell``."""

    seed: int
    duration: float
    distance: float
    fell: bool

    @property
    def speed(self) -> float:
        """Mean forward speed (m/s): distance / duration."""
        return self.distance / self.duration if self.duration > 0 else 0.0

    def walks(self, speed: float = 0.5, duration: float = 10.0) -> bool:
        """Whether the run lasted ``duration`` s without a fall at a mean speed ≥ ``speed``."""
        return (not self.fell) and self.duration >= duration - 1e-9 and self.speed >= speed


def walk_runs(training: Training, seeds, **env_options) -> list[WalkRun]:
    """One :class:`WalkRun` per seed of a ``"quadruped/walk"`` policy."""
    env, policy = _policy(training, "quadruped/walk", env_options)
    model = env.physics.model
    start = float(model.key_qpos[model.name2id("stand", "key"), 0])  # every episode starts here
    runs = []
    for seed in seeds:
        episode = rollout(env, policy, seed=int(seed))
        runs.append(
            WalkRun(
                int(seed),
                episode.length * env.control_timestep(),
                float(env.physics.data.qpos[0]) - start,
                episode.terminated,
            )
        )
    return runs

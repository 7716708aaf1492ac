"""Behaviour cloning against DAgger on the reaching task: what a run returns and what it costs.

Behaviour cloning fits a policy to the expert's actions on the expert's states. Its own small
errors take it to states the expert never visited, where its errors are larger: the error
compounds along the episode (Ross and Bagnell 2010: the expected cost grows as ``T² ε`` for a
per-step error ``ε``, against ``T ε`` when the learner is trained on its own state
distribution). DAgger (Ross, Gordon and Bagnell 2011) trains on that distribution: roll the
learner out, ask the expert what it should have done at every state it visited, add those
labelled states to the data, fit again.

:class:`DaggerRun` is what the exercise ``dagger`` returns; :func:`compounding_error` measures
the drift of a policy along its own rollouts; :func:`data_efficiency` compares both learners
for the same number of labelled episodes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from labkit.imitation.policies import FeaturePolicy
from labkit.imitation.reaching import (
    OBSERVATION_SIZE,
    Policy,
    ReachingTask,
    evaluate,
    expert_dataset,
    rollout,
)
from labkit.returns import register_return_type
from labkit.validation import whole

__all__ = [
    "CompoundingError",
    "DaggerRun",
    "DataEfficiency",
    "compounding_error",
    "data_efficiency",
]


@dataclass(frozen=True, eq=False)
class DaggerRun:
    """A DAgger run: ``policies[0]`` fitted to the expert's data alone (behaviour cloning),
    ``policies[i]`` after round ``i``; the aggregated data set, ``observations`` (N, 13) and the
    expert's labels ``actions`` (N, 7), its first ``sizes[0]`` rows the expert's data, and
    ``sizes[i]`` the rows that ``policies[i]`` was fitted to."""

    policies: tuple[FeaturePolicy, ...]
    observations: np.ndarray
    actions: np.ndarray
    sizes: tuple[int, ...]

    def __post_init__(self):
        policies = tuple(self.policies)
        if not policies or not all(isinstance(p, FeaturePolicy) for p in policies):
            raise TypeError(
                "DaggerRun.policies must be a non-empty list of FeaturePolicy (one per fit: "
                f"the first on the expert's data, then one per round), got {self.policies!r}"
            )
        observations = np.asarray(self.observations, dtype=float)
        actions = np.asarray(self.actions, dtype=float)
        if observations.ndim != 2 or observations.shape[1] != OBSERVATION_SIZE:
            raise ValueError(
                f"DaggerRun.observations must have shape (N, {OBSERVATION_SIZE}), "
                f"got shape {observations.shape}"
            )
        if actions.shape != (len(observations), 7):
            raise ValueError(
                f"DaggerRun.actions must have shape ({len(observations)}, 7): one expert label "
                f"per observation, got shape {actions.shape}"
            )
        sizes = tuple(int(s) for s in self.sizes)
        if len(sizes) != len(policies):
            raise ValueError(
                f"DaggerRun.sizes must hold one data set size per policy ({len(policies)}), "
                f"got {len(sizes)}"
            )
        if sizes and (sizes[-1] != len(observations) or list(sizes) != sorted(sizes)):
            raise ValueError(
                f"DaggerRun.sizes must grow to the number of rows ({len(observations)}), "
                f"got {sizes}"
            )
        object.__setattr__(self, "policies", policies)
        object.__setattr__(self, "observations", observations)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "sizes", sizes)

    @property
    def policy(self) -> FeaturePolicy:
        """The last policy, fitted to all the data."""
        return self.policies[-1]

    @property
    def rounds(self) -> int:
        """The number of DAgger rounds (``len(policies) − 1``)."""
        return len(self.policies) - 1


def _run_from_plain(policies, observations, actions, sizes) -> DaggerRun:
    if not isinstance(policies, list) or not isinstance(sizes, list):
        raise TypeError("a DaggerRun travels as a list of policies, two arrays, a list of sizes")
    return DaggerRun(tuple(policies), observations, actions, tuple(sizes))


register_return_type(
    DaggerRun,
    "dagger_run",
    lambda r: (list(r.policies), r.observations, r.actions, list(r.sizes)),
    _run_from_plain,
)


@dataclass(frozen=True)
class CompoundingError:
    """A policy's action error ``‖π(o_t) − π*(o_t)‖`` (rad/s) at each step ``t``, mean over the
    episodes: ``own`` (T,) along its own rollouts, ``expert`` (T,) along the expert's from the
    same starts."""

    own: np.ndarray
    expert: np.ndarray
    episodes: int


def compounding_error(
    task: ReachingTask, policy: Policy, episodes: int, rng: np.random.Generator
) -> CompoundingError:
    """:class:`CompoundingError` of ``policy`` over ``episodes`` episodes sampled with ``rng``.

    Both curves start at the same error (the same first state); where ``own`` rises above
    ``expert`` the learner has drifted to states the expert's data did not cover.
    """
    if not isinstance(task, ReachingTask):
        raise TypeError(f"task must be a ReachingTask, got {type(task).__name__}")
    own, expert = [], []
    for _ in range(whole(episodes, "episodes")):
        q0, goal = task.sample(rng)
        mine = rollout(task, policy, q0, goal)
        theirs = rollout(task, task.expert_policy, q0, goal)
        own.append(np.linalg.norm(mine.actions - mine.expert_actions, axis=1))
        predicted = np.array([policy(o) for o in theirs.observations])
        expert.append(np.linalg.norm(predicted - theirs.expert_actions, axis=1))
    return CompoundingError(np.mean(own, axis=0), np.mean(expert, axis=0), len(own))


@dataclass(frozen=True)
class DataEfficiency:
    """Success rates against the number of labelled episodes: ``episodes`` (k,), behaviour
    cloning on that many expert episodes ``bc`` (k,), DAgger's policy after the rounds that
    bring it to that many ``dagger`` (k,), each over ``test_episodes`` test episodes."""

    episodes: np.ndarray
    bc: np.ndarray
    dagger: np.ndarray
    test_episodes: int


def data_efficiency(
    task: ReachingTask,
    fit_policy: Callable[[np.ndarray, np.ndarray], Policy],
    dagger: Callable[..., DaggerRun],
    *,
    demos: int = 10,
    rounds: int = 5,
    episodes: int = 5,
    test_episodes: int = 40,
    seed: int = 0,
) -> DataEfficiency:
    """Behaviour cloning and DAgger for the same labelled data.

    DAgger starts from ``demos`` expert episodes and adds ``episodes`` of its own per round;
    behaviour cloning gets ``demos + i · episodes`` expert episodes for each round ``i``. Both
    are evaluated on the same ``test_episodes`` (drawn with ``seed + 1000``). ``fit_policy``
    and ``dagger`` are the exercises' (``dagger(task, observations, actions, rounds, episodes,
    rng)``).
    """
    counts = [demos + i * episodes for i in range(rounds + 1)]
    rng = np.random.default_rng(seed)
    observations, actions = expert_dataset(task, demos, rng)
    run = dagger(task, observations, actions, rounds, episodes, rng)
    if not isinstance(run, DaggerRun):
        raise TypeError(f"dagger must return a DaggerRun, got {type(run).__name__}")
    extra_x, extra_y = expert_dataset(task, counts[-1] - demos, np.random.default_rng(seed + 1))
    per = task.horizon
    bc, dagger_success = [], []
    for i, count in enumerate(counts):
        rows = (count - demos) * per
        x = np.vstack([observations, extra_x[:rows]])
        y = np.vstack([actions, extra_y[:rows]])
        test = np.random.default_rng(seed + 1000)
        bc.append(evaluate(task, fit_policy(x, y), test_episodes, test).success_rate)
        test = np.random.default_rng(seed + 1000)
        dagger_success.append(evaluate(task, run.policies[i], test_episodes, test).success_rate)
    return DataEfficiency(np.array(counts), np.array(bc), np.array(dagger_success), test_episodes)

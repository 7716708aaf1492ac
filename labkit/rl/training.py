"""What a learner keeps and returns: the running observation statistics and a training record.

* :class:`Normaliser` — the running count, mean and sum of squared deviations of every
  observation number seen so far (the exercise ``normaliser_update`` merges a batch in), with
  the standard deviation a policy divides by;
* :class:`Training` — what a training run returns: the policy (its kind, parameters and the
  normaliser it was trained with), the learning curve and the environment steps it used;
* :func:`evaluate` — the grader's and the notebook's own measure of a trained policy: its
  returns on seeded episodes, with :func:`labkit.rl.rollout`, in this process.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from labkit.returns import register_return_type
from labkit.rl.environments import make
from labkit.rl.policies import POLICIES, make_policy, parameter_shape
from labkit.rl.rollouts import Episode, observation_size, rollout
from labkit.validation import as_array, whole

__all__ = ["Normaliser", "Training", "evaluate"]

#: the smallest standard deviation a policy divides by, so that an observation number that has
#: barely moved yet (a joint at rest in the first episodes) is not blown up
MIN_STD = 1e-2


@dataclass(frozen=True, eq=False)
class Normaliser:
    """Running statistics of observations (n,): ``count`` seen, their ``mean`` and ``m2``, the
    sum of squared deviations from the mean (Welford's accumulator), so that the variance is
    ``m2 / count``. :meth:`empty` starts one; the exercise ``normaliser_update`` adds a batch."""

    count: int
    mean: np.ndarray
    m2: np.ndarray

    def __post_init__(self):
        count = whole(self.count, "Normaliser.count", 0)
        mean = as_array(self.mean, "Normaliser.mean", (None,))
        m2 = as_array(self.m2, "Normaliser.m2", (None,))
        if m2.shape != mean.shape:
            raise ValueError(
                f"Normaliser.m2 must have the shape of the mean {mean.shape}, got {m2.shape}"
            )
        if np.any(m2 < -1e-9 * (1.0 + np.abs(m2).max())):
            raise ValueError("Normaliser.m2 is a sum of squares and cannot be negative")
        object.__setattr__(self, "count", count)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "m2", np.maximum(m2, 0.0))

    @classmethod
    def empty(cls, size: int) -> Normaliser:
        """No observation seen yet: count 0, mean 0, m2 0 for ``size`` numbers."""
        return cls(0, np.zeros(int(size)), np.zeros(int(size)))

    @property
    def size(self) -> int:
        return len(self.mean)

    @property
    def variance(self) -> np.ndarray:
        """``m2 / count`` (0 before any observation)."""
        return self.m2 / max(self.count, 1)

    @property
    def std(self) -> np.ndarray:
        """The standard deviation a policy divides by: 1 until two observations are in (no
        spread to measure yet), then at least :data:`MIN_STD`."""
        if self.count < 2:
            return np.ones(self.size)
        return np.maximum(np.sqrt(self.variance), MIN_STD)


register_return_type(
    Normaliser,
    "normaliser",
    lambda n: (n.count, n.mean, n.m2),
    lambda count, mean, m2: Normaliser(count, mean, m2),
)


def _sizes(environment: str) -> tuple[int, int]:
    """(observation size n, action size m) of ``environment``."""
    env = make(environment, seed=0)
    return observation_size(env), int(env.action_spec().shape[0])


@dataclass(frozen=True, eq=False)
class Training:
    """A training run: ``environment`` (its name for :func:`labkit.rl.make`), the policy
    ``kind`` and ``params`` (``labkit.rl.make_policy``), the ``normaliser`` it acts with, the
    learning ``curve`` (one mean return per iteration) and the environment ``steps`` used."""

    environment: str
    kind: str
    params: np.ndarray
    normaliser: Normaliser
    curve: np.ndarray
    steps: int
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in POLICIES:
            raise ValueError(
                f"unknown policy kind {self.kind!r}; valid kinds: {', '.join(POLICIES)}"
            )
        params = np.asarray(self.params, dtype=float)
        if params.ndim != 2 or not np.all(np.isfinite(params)):
            raise ValueError(f"Training.params must be a finite (m, k) matrix, got {params.shape}")
        if not isinstance(self.normaliser, Normaliser):
            raise TypeError(
                f"Training.normaliser must be a Normaliser, got {type(self.normaliser).__name__}"
            )
        curve = np.asarray(self.curve, dtype=float)
        if curve.ndim != 1:
            raise ValueError(f"Training.curve must be one return per iteration, got {curve.shape}")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "curve", curve)
        object.__setattr__(self, "steps", int(self.steps))
        object.__setattr__(self, "options", dict(self.options))

    @classmethod
    def untrained(cls, environment: str, kind: str = "linear", **policy_options) -> Training:
        """θ = 0 on ``environment`` (the action is the policy's bias, zero): a policy to look at
        before any learning."""
        n, m = _sizes(environment)
        shape = parameter_shape(
            kind, n, m, **{k: v for k, v in policy_options.items() if k == "features"}
        )
        return cls(
            environment, kind, np.zeros(shape), Normaliser.empty(n), np.zeros(0), 0, policy_options
        )

    @classmethod
    def constant(cls, environment: str, action) -> Training:
        """The linear policy that always answers ``action`` (θ = [0 | action]): a fixed
        behaviour to measure a reward on (the quadruped's dive, a held pose)."""
        n, m = _sizes(environment)
        action = np.asarray(action, dtype=float)
        if action.shape != (m,) or not np.all(np.isfinite(action)):
            raise ValueError(
                f"{environment} takes a finite action of shape ({m},), got shape {action.shape}"
            )
        params = np.zeros(parameter_shape("linear", n, m))
        params[:, -1] = action
        return cls(environment, "linear", params, Normaliser.empty(n), np.zeros(0), 0)

    def policy(self, observation_size: int, action_size: int):
        """The trained policy as a function of the flat observation."""
        return make_policy(
            self.kind,
            self.params,
            observation_size,
            action_size,
            mean=self.normaliser.mean,
            std=self.normaliser.std,
            **self.options,
        )


register_return_type(
    Training,
    "training",
    lambda t: (t.environment, t.kind, t.params, t.normaliser, t.curve, t.steps, t.options),
    lambda *parts: Training(*parts),
)


def evaluate(training: Training, seeds, **env_options) -> list[Episode]:
    """The episodes of ``training``'s policy from each of ``seeds`` (in this process)."""
    if not isinstance(training, Training):
        raise TypeError(f"training must be a Training, got {type(training).__name__}")
    env = make(training.environment, **env_options)
    policy = training.policy(observation_size(env), int(env.action_spec().shape[0]))
    return [rollout(env, policy, seed=int(seed)) for seed in seeds]

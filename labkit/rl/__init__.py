"""Reinforcement learning on MuJoCo (notebook 05): environments in dm_control's conventions,
episodes as data, and rollouts over both cores.

* :func:`make` — ``"cartpole/swingup"`` (dm_control's suite), ``"franka/reach"``
  (:mod:`~labkit.rl.franka_reach`) and ``"quadruped/walk"`` (:mod:`~labkit.rl.quadruped_walk`),
  each a ``dm_env.Environment``: seeded resets, ``dm_env`` time steps, action and observation
  specs, an episode limit;
* :func:`rollout` and :class:`Episode` — one episode of a policy, as arrays
  (:mod:`~labkit.rl.rollouts`);
* :class:`ParallelRollouts` — worker processes that evaluate batches of policy parameters
  (:mod:`~labkit.rl.policies`: ``"linear"``, ``"fourier"``, ``"mlp"``) and send back episodes
  or returns (:mod:`~labkit.rl.parallel`);
* :mod:`~labkit.rl.batched` — the cartpole swing-up as K copies in one MuJoCo model, stepped
  together (~20× the steps per second), for long training runs;
* :func:`trained` — the policies the package ships (:mod:`~labkit.rl.saved`: the benchmark's
  runs, one per environment), and :mod:`~labkit.rl.measures`, the benchmark's targets in the
  tasks' units (final distances, walking runs).

The learners (REINFORCE, CEM, ARS) are the student's (``solutions/rl.py``).
"""

from labkit.rl import batched, franka_reach, measures, policies, quadruped_walk, saved
from labkit.rl.environments import ENVIRONMENTS, make
from labkit.rl.parallel import ParallelRollouts
from labkit.rl.policies import (
    POLICIES,
    FourierPolicy,
    LinearPolicy,
    MlpPolicy,
    make_policy,
    parameter_shape,
)
from labkit.rl.rollouts import Episode, flatten_observation, observation_size, reseed, rollout
from labkit.rl.saved import trained

__all__ = [
    "ENVIRONMENTS",
    "POLICIES",
    "Episode",
    "FourierPolicy",
    "LinearPolicy",
    "MlpPolicy",
    "ParallelRollouts",
    "batched",
    "flatten_observation",
    "franka_reach",
    "make",
    "make_policy",
    "measures",
    "observation_size",
    "parameter_shape",
    "policies",
    "quadruped_walk",
    "reseed",
    "rollout",
    "saved",
    "trained",
]

"""dm_control's cartpole swing-up, K episodes at once in one MuJoCo model: the same task,
~20× the environment steps per second of the suite's own environment, for long training runs.

Why: on ``"cartpole/swingup"`` a step of the suite's environment is ~90 % Python (the
reward's three ``rewards.tolerance`` calls, named indexing, the time step's dict), so one
core gives ~7k steps/s, while the physics alone runs at ~160k. Here the K copies of the
cart and pole live side by side in one model (the suite's own MJCF, the cart's body
repeated; contacts are off in that model, so the copies do not touch), one ``mj_step``
advances all of them, and the observation and the reward are computed for all K at once
with the suite's own formula (``dm_control.utils.rewards.tolerance`` on arrays). The
policies run batched too (:func:`labkit.rl.policies.make_policies`).

The same task, checked (tests/test_rl_batched.py): a copy starts from the state the suite's
``Balance.initialize_episode`` draws from ``RandomState(seed)`` (to the bit), and from the
same state a step gives the suite's next observation and reward to rounding. Over a
1000-step episode the copies drift from the suite's by up to ~1e-5 in the observation
(one solver for all the copies' slider limits; the rest is bit-identical with one copy), so
a policy scores within ~1e-6 of its suite return on most seeds, and where the pole's motion
is chaotic it can differ more: train here, and measure on the suite's environment.

* :class:`CartpoleBatch` — the K-copy model: ``reset(seeds)``, ``step(actions)``;
* :class:`BatchedRollouts` — :class:`~labkit.rl.ParallelRollouts`' ``evaluate`` and
  ``returns`` for ``"cartpole/swingup"`` on batches: each worker process steps its share of
  the candidates in lockstep.

Measured on this 2-core machine (one core each, MLP of 128 units, K = 64): ~270k environment
steps/s a process, against ~6.5k for the suite's environment in :func:`labkit.rl.rollout`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping

import mujoco
import numpy as np
from dm_control.suite import cartpole
from dm_control.utils import rewards
from lxml import etree

from labkit.rl.parallel import _context, _worker_count
from labkit.rl.policies import _kind, make_policies, make_policy, parameter_shape
from labkit.rl.rollouts import Episode
from labkit.validation import whole

__all__ = ["BATCHED", "BatchedRollouts", "CartpoleBatch"]

#: the environments that have a batched copy
BATCHED = ("cartpole/swingup",)


def _replicated_model(size: int) -> mujoco.MjModel:
    """The suite's cartpole MJCF with the cart body (and its motor) repeated ``size`` times;
    copy k > 0 has its names suffixed ``_k``."""
    xml, assets = cartpole.get_model_and_assets()
    root = etree.fromstring(xml.encode() if isinstance(xml, str) else xml)
    world, actuators = root.find("worldbody"), root.find("actuator")
    cart, motor = world.find("body[@name='cart']"), actuators.find("motor[@name='slide']")
    for k in range(1, size):
        body = copy.deepcopy(cart)
        for element in body.iter():
            if "name" in element.attrib:
                element.set("name", f"{element.get('name')}_{k}")
        world.append(body)
        copied = copy.deepcopy(motor)
        copied.set("name", f"slide_{k}")
        copied.set("joint", f"slider_{k}")
        actuators.append(copied)
    return mujoco.MjModel.from_xml_string(etree.tostring(root), assets)


class CartpoleBatch:
    """``size`` K copies of ``dm_control.suite``'s cartpole swing-up in one model.

    ``reset(seeds)`` starts copy k where the suite's task starts with ``RandomState(seeds[k])``
    and returns the observations (K, 5): cart position, the pole's cos and sin (the suite's
    ``bounded_position``), then the slider and hinge velocities, the order of
    :func:`labkit.rl.flatten_observation`. ``step(actions)`` applies actions (K,), clipped to
    [−1, 1], and returns the next observations and the rewards (K,) of the suite's smooth
    reward: upright · centred · small control · small velocity.
    """

    #: steps in an episode: the suite's 10 s at its 0.01 s control step
    STEPS = 1000

    def __init__(self, size: int):
        self.size = whole(size, "size")
        self.model = model = _replicated_model(self.size)
        self.data = mujoco.MjData(model)

        def named(base):  # the copies' names of the suite's ``base``
            return [base if k == 0 else f"{base}_{k}" for k in range(self.size)]

        sliders = [model.joint(n) for n in named("slider")]
        hinges = [model.joint(n) for n in named("hinge_1")]
        self._slider = np.array([model.jnt_qposadr[j.id] for j in sliders])
        self._hinge = np.array([model.jnt_qposadr[j.id] for j in hinges])
        self._slider_v = np.array([model.jnt_dofadr[j.id] for j in sliders])
        self._hinge_v = np.array([model.jnt_dofadr[j.id] for j in hinges])
        self._pole = np.array([model.body(n).id for n in named("pole_1")])
        self._motor = np.array([model.actuator(n).id for n in named("slide")])

    def reset(self, seeds) -> np.ndarray:
        """Start every copy from its seed's state; the observations (K, 5)."""
        seeds = list(seeds)
        if len(seeds) != self.size:
            raise ValueError(f"give one seed per copy ({self.size}), got {len(seeds)}")
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        for k, seed in enumerate(seeds):
            # Balance.initialize_episode(swing_up=True) with one pole, draw by draw
            random = np.random.RandomState(int(seed))
            data.qpos[self._slider[k]] = 0.01 * random.randn()
            data.qpos[self._hinge[k]] = np.pi + 0.01 * random.randn()
            random.randn(0)  # qpos[2:], empty with one pole
            velocity = 0.01 * random.randn(2)
            data.qvel[self._slider_v[k]], data.qvel[self._hinge_v[k]] = velocity
        mujoco.mj_forward(model, data)
        return self.observe()

    def observe(self) -> np.ndarray:
        """The observations (K, 5) of the current state."""
        data = self.data
        pole = data.xmat[self._pole]  # row-major 3×3: zz is 8, xz is 2
        return np.column_stack(
            (
                data.qpos[self._slider],
                pole[:, 8],
                pole[:, 2],
                data.qvel[self._slider_v],
                data.qvel[self._hinge_v],
            )
        )

    def step(self, actions) -> tuple[np.ndarray, np.ndarray]:
        """One control step of every copy: (observations (K, 5), rewards (K,))."""
        u = np.clip(np.asarray(actions, dtype=float).reshape(self.size), -1.0, 1.0)
        model, data = self.model, self.data
        data.ctrl[self._motor] = u
        # dm_control's Physics.step with RK4: mj_step, then mj_step1 for the new kinematics
        mujoco.mj_step(model, data)
        mujoco.mj_step1(model, data)
        observations = self.observe()
        # the suite's Balance._get_reward(sparse=False), on arrays
        upright = (observations[:, 1] + 1) / 2
        centred = (1 + rewards.tolerance(observations[:, 0], margin=2)) / 2
        control = rewards.tolerance(u, margin=1, value_at_margin=0, sigmoid="quadratic")
        small_control = (4 + control) / 5
        small_velocity = (1 + rewards.tolerance(observations[:, 4], margin=5)) / 2
        return observations, upright * small_control * small_velocity * centred


class _BatchWorker:
    """What a worker process holds: one CartpoleBatch per batch size, the policy settings."""

    def __init__(self, policy: str, policy_options: dict, max_steps: int | None):
        self.policy = policy
        self.policy_options = policy_options
        self.steps = min(max_steps or CartpoleBatch.STEPS, CartpoleBatch.STEPS)
        self.batches: dict[int, CartpoleBatch] = {}

    def run(self, task: tuple) -> list:
        params, seeds, mean, std, full = task
        size = len(params)
        if size not in self.batches:
            self.batches[size] = CartpoleBatch(size)
        batch = self.batches[size]
        policies = make_policies(
            self.policy, params, 5, 1, mean=mean, std=std, **self.policy_options
        )
        x = batch.reset(seeds)
        observations, actions, rewards_ = [x], [], []
        for _ in range(self.steps):
            a = np.clip(policies(x), -1.0, 1.0)
            if not np.all(np.isfinite(a)):
                raise ValueError("a policy returned a non-finite action")
            x, r = batch.step(a[:, 0])
            rewards_.append(r)
            if full:  # the returns alone need only the rewards
                observations.append(x)
                actions.append(a)
        r = np.array(rewards_)  # (T, K); summed as Episode.total_return sums
        if not full:
            return [(float(r[:, k].sum()), self.steps, False) for k in range(size)]
        o, a = np.array(observations), np.array(actions)  # (T + 1, K, 5), (T, K, 1)
        return [Episode(o[:, k], a[:, k], r[:, k], False, int(seeds[k])) for k in range(size)]


_worker: _BatchWorker | None = None


def _start_worker(policy: str, policy_options: dict, max_steps):
    global _worker
    _worker = _BatchWorker(policy, policy_options, max_steps)


def _run(task: tuple) -> list:
    return _worker.run(task)


class BatchedRollouts:
    """:class:`~labkit.rl.ParallelRollouts`' interface for ``"cartpole/swingup"``, on
    :class:`CartpoleBatch`: ``evaluate(params, seeds, mean=, std=)`` gives one
    :class:`~labkit.rl.Episode` per candidate and ``returns`` their returns; the K candidates
    are split among ``workers`` processes (0: this process), each stepping its share in
    lockstep. Use it as a context manager. ``name`` must be one of :data:`BATCHED`."""

    def __init__(
        self,
        name: str,
        workers: int = 2,
        *,
        policy: str = "linear",
        policy_options: Mapping | None = None,
        max_steps: int | None = None,
    ):
        if name not in BATCHED:
            raise ValueError(
                f"no batched copy of {name!r}; valid names: {', '.join(BATCHED)} "
                "(use labkit.rl.ParallelRollouts for the others)"
            )
        self.name, self.workers, self.policy = name, _worker_count(workers), _kind(policy)
        self.policy_options = dict(policy_options or {})
        self.max_steps = None if max_steps is None else whole(max_steps, "max_steps (or None)")
        self.observation_size, self.action_size = 5, 1
        self.parameter_shape = parameter_shape(
            policy, 5, 1, **{k: v for k, v in self.policy_options.items() if k == "features"}
        )
        make_policy(policy, np.zeros(self.parameter_shape), 5, 1, **self.policy_options)
        self.steps_taken = 0
        settings = (policy, self.policy_options, self.max_steps)
        self._local = _BatchWorker(*settings) if self.workers == 0 else None
        self._pool = (
            None if self.workers == 0 else _context().Pool(self.workers, _start_worker, settings)
        )
        self._open = True

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        self._open = False
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> BatchedRollouts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.terminate()

    def _tasks(self, params, seeds, mean, std, full: bool) -> list[tuple]:
        batch = np.array(params, dtype=float)
        size = int(np.prod(self.parameter_shape))
        if batch.ndim < 2 or batch.shape[1:] not in (self.parameter_shape, (size,)):
            raise ValueError(
                f"params must have shape (K, {', '.join(map(str, self.parameter_shape))}) or "
                f"(K, {size}): K candidate {self.policy} policies; got shape {batch.shape}"
            )
        if isinstance(seeds, int | np.integer) and not isinstance(seeds, bool):
            seeds = [int(seeds)] * len(batch)
        seeds = [int(s) for s in seeds]
        if len(seeds) != len(batch) or min(seeds, default=0) < 0:
            raise ValueError(
                f"give one non-negative seed per candidate ({len(batch)}), got {len(seeds)}"
            )
        make_policies(self.policy, batch[:1], 5, 1, mean=mean, std=std, **self.policy_options)
        mean = None if mean is None else np.asarray(mean, dtype=float)
        std = None if std is None else np.asarray(std, dtype=float)
        shares = np.array_split(np.arange(len(batch)), max(self.workers, 1))
        return [(batch[i], [seeds[j] for j in i], mean, std, full) for i in shares if len(i)]

    def _map(self, tasks: list[tuple]) -> list:
        if not self._open:
            raise RuntimeError(f"{self!r} is closed; make a new one")
        if self._local is not None:
            parts = [self._local.run(t) for t in tasks]
        else:
            parts = self._pool.map(_run, tasks)
        return [result for part in parts for result in part]

    def evaluate(self, params, seeds, *, mean=None, std=None) -> list[Episode]:
        """One :class:`~labkit.rl.Episode` per candidate (as ``ParallelRollouts.evaluate``)."""
        episodes = self._map(self._tasks(params, seeds, mean, std, True))
        self.steps_taken += sum(e.length for e in episodes)
        return episodes

    def returns(self, params, seeds, *, mean=None, std=None) -> np.ndarray:
        """The returns (K,) of :meth:`evaluate`, without building the episodes."""
        results = self._map(self._tasks(params, seeds, mean, std, False))
        self.steps_taken += sum(length for _, length, _ in results)
        return np.array([total for total, _, _ in results])

    def __repr__(self) -> str:
        where = f"{self.workers} workers" if self.workers else "in this process"
        return f"BatchedRollouts({self.name!r}, {where}, policy={self.policy!r})"

"""Rollouts in parallel worker processes: :class:`ParallelRollouts`.

:class:`ParallelRollouts` — worker processes, each owning one environment, that evaluate a
batch of policy *parameters* (a kind of :mod:`labkit.rl.policies` and one weight array per
candidate) and send back episodes or returns as data: what a learner such as ARS or CEM
needs per iteration, with the CPU's cores busy. Nothing of the caller runs in the
workers, so a student's learner stays in the student's process.

Candidate k, parameters ``W_k`` and seed ``s_k``, is one :func:`~labkit.rl.rollouts.rollout`
with seed ``s_k`` of the policy :func:`~labkit.rl.policies.make_policy` builds from ``W_k``,
in whichever worker is free; the results come back in the candidates' order, the same
episodes and returns, to the bit, as a loop of ``rollout`` in this process gives
(tests/test_rl_environments.py).

Workers are started with multiprocessing's ``"forkserver"`` context (``"spawn"`` where there
is none): a plain fork of a process that has MuJoCo's or EGL's threads and contexts can hang.
The fork server preloads :mod:`labkit.rl`, so each worker starts without importing MuJoCo
and dm_control again.

Measured on this 2-core machine (environment steps per second, zero linear policy, one loop
of :func:`~labkit.rl.rollouts.rollout` against 2 workers; the machine is shared, so the
second core is not always free, and the range is what the runs gave):

====================  ========  =============  ===============  ============
environment           mj_step   one loop       2 workers        speed-up
====================  ========  =============  ===============  ============
cartpole/swingup      161k      14.6k          26.8k–27.2k      1.85–1.87
franka/reach (×50)    3.8k      3.4k–3.5k      3.1k–6.6k        0.90–1.94
quadruped/walk (×10)  12.7k     7.7k–8.9k      8.7k–14.3k       1.14–1.96
====================  ========  =============  ===============  ============

("mj_step": the model's physics steps of one environment step, alone.) Per CPU-second, a
worker does 86–98 % of the steps of the plain loop: the process overhead (a task and its
result through a pipe per episode) is small, and the low speed-ups are runs where another
job held a core (two bare mj_step loops also ran at half speed each then). What dominates
a step: the simulation for the Franka (~90 %) and the quadruped (~70 %); for the cartpole,
dm_control's reward (three ``rewards.tolerance`` calls, ~45 % of the step) and named
indexing, the simulation only ~6 % (profiled).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Mapping

import numpy as np
from tqdm.auto import tqdm

from labkit.rl.environments import make
from labkit.rl.policies import _kind, make_policy, parameter_shape
from labkit.rl.rollouts import Episode, observation_size, rollout
from labkit.validation import whole

__all__ = ["ParallelRollouts"]


class _Worker:
    """An environment and the settings to rebuild policies: what each worker process holds."""

    def __init__(self, env, policy: str, policy_options: dict, max_steps: int | None):
        self.env = env
        self.policy = policy
        self.policy_options = policy_options
        self.sizes = (observation_size(env), int(env.action_spec().shape[0]))
        self.max_steps = max_steps

    def run(self, task: tuple) -> Episode | tuple[float, int, bool]:
        """One episode: the Episode, or (return, length, terminated) when not ``full``."""
        params, seed, mean, std, full = task
        n, m = self.sizes
        policy = make_policy(self.policy, params, n, m, mean=mean, std=std, **self.policy_options)
        episode = rollout(self.env, policy, seed=seed, max_steps=self.max_steps)
        if full:
            return episode
        return episode.total_return, episode.length, episode.terminated


#: the worker of this process (set by _start_worker in a worker process)
_worker: _Worker | None = None


def _start_worker(name: str, env_options: dict, policy: str, policy_options: dict, max_steps):
    global _worker
    _worker = _Worker(make(name, seed=0, **env_options), policy, policy_options, max_steps)


def _run(task: tuple) -> Episode | tuple[float, int, bool]:
    return _worker.run(task)


def _worker_count(workers) -> int:
    return whole(workers, "workers (0: in this process)", 0)


def _context() -> multiprocessing.context.BaseContext:
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        # Each worker forks from a server that has imported these once (MuJoCo, dm_control):
        # 2 workers and their first episodes took 1.15 s without, 0.75 s with (measured, the
        # server's own start included). Applies when the server starts: at the first pool.
        context.set_forkserver_preload(["labkit.rl"])
        return context
    return multiprocessing.get_context("spawn")


class ParallelRollouts:
    """``workers`` processes, each with its own ``make(name, **env_options)``, that roll out
    policies of kind ``policy`` (:data:`~labkit.rl.policies.POLICIES`) given as parameters.

    Use it as a context manager (the workers stop at the end of the ``with``)::

        with ParallelRollouts("franka/reach", workers=2) as pool:
            W = np.zeros((16, *pool.parameter_shape))
            G = pool.returns(W, seeds=0)             # (16,) returns
            episodes = pool.evaluate(W, seeds=range(16))

    ``workers=0`` rolls out in this process (no worker; for debugging and for one core).
    ``policy_options`` go to :func:`~labkit.rl.policies.make_policy` (``features``,
    ``bandwidth``, ``feature_seed`` of ``"fourier"`` and ``"mlp"``); ``max_steps`` cuts every
    episode.
    :attr:`steps_taken` counts the environment steps of all episodes so far.
    """

    def __init__(
        self,
        name: str,
        workers: int = 2,
        *,
        policy: str = "linear",
        env_options: Mapping | None = None,
        policy_options: Mapping | None = None,
        max_steps: int | None = None,
    ):
        self.name = name
        self.workers = _worker_count(workers)
        self.policy = _kind(policy)
        self.env_options = dict(env_options or {})
        self.policy_options = dict(policy_options or {})
        self.max_steps = None if max_steps is None else whole(max_steps, "max_steps (or None)")
        # Made here first, so that a bad name or option fails in this process with its own
        # message (a worker whose start fails would be restarted by the pool forever).
        env = make(name, seed=0, **self.env_options)
        self.observation_size = observation_size(env)
        self.action_size = int(env.action_spec().shape[0])
        self.parameter_shape = parameter_shape(
            policy,
            self.observation_size,
            self.action_size,
            **{k: v for k, v in self.policy_options.items() if k == "features"},
        )
        # a policy built once here checks the policy options before any worker sees them
        make_policy(
            policy,
            np.zeros(self.parameter_shape),
            self.observation_size,
            self.action_size,
            **self.policy_options,
        )
        self.steps_taken = 0
        self._pool = None
        self._local = None
        if self.workers == 0:
            self._local = _Worker(env, policy, self.policy_options, self.max_steps)
        else:
            settings = (name, self.env_options, policy, self.policy_options, self.max_steps)
            self._pool = _context().Pool(self.workers, _start_worker, settings)
        self._open = True

    # ------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Stop the workers once they have finished (idempotent)."""
        self._open = False
        self._local = None
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def terminate(self) -> None:
        """Stop the workers now, without waiting for running episodes."""
        self._open = False
        self._local = None
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> ParallelRollouts:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        if kind is None:
            self.close()
        else:
            self.terminate()

    def __del__(self):
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.terminate()

    # ------------------------------------------------------------ evaluation
    def _tasks(self, params, seeds, mean, std, full: bool) -> list[tuple]:
        try:
            batch = np.array(params, dtype=float)
        except (TypeError, ValueError) as error:
            raise ValueError(
                f"params must be a batch of parameter arrays (K, {self.parameter_shape}), "
                f"got {params!r}"
            ) from error
        size = int(np.prod(self.parameter_shape))
        if batch.shape[1:] == (size,):
            batch = batch.reshape(len(batch), *self.parameter_shape)
        if batch.ndim != 3 or batch.shape[1:] != self.parameter_shape:
            raise ValueError(
                f"params must have shape (K, {', '.join(map(str, self.parameter_shape))}) or "
                f"(K, {size}): K candidate {self.policy} policies for {self.name}; got shape "
                f"{batch.shape}" + (" (for one policy use params[None])" if batch.ndim == 2 else "")
            )
        if isinstance(seeds, int | np.integer) and not isinstance(seeds, bool):
            seeds = [int(seeds)] * len(batch)
        seeds = list(seeds)
        if len(seeds) != len(batch):
            raise ValueError(f"give one seed per candidate ({len(batch)}), got {len(seeds)}")
        for seed in seeds:
            whole(seed, "each seed", 0)
        # checks mean and std here, with the caller's shapes in the message
        make_policy(
            self.policy,
            batch[0],
            self.observation_size,
            self.action_size,
            mean=mean,
            std=std,
            **self.policy_options,
        )
        mean = None if mean is None else np.asarray(mean, dtype=float)
        std = None if std is None else np.asarray(std, dtype=float)
        return [(w, int(s), mean, std, full) for w, s in zip(batch, seeds, strict=True)]

    def _map(self, tasks: list[tuple], progress: bool) -> list:
        if not self._open:
            raise RuntimeError(f"{self!r} is closed; make a new one")
        bar = tqdm(total=len(tasks), desc=self.name, unit="episode", disable=not progress)
        results = []
        with bar:
            if self._local is not None:
                source = map(self._local.run, tasks)
            else:
                source = self._pool.imap(_run, tasks)
            for result in source:
                results.append(result)
                bar.update()
        return results

    def evaluate(
        self, params, seeds, *, mean=None, std=None, progress: bool = False
    ) -> list[Episode]:
        """One :class:`Episode` per candidate: ``params`` (K, *parameter_shape) (or (K, P)
        flat), ``seeds`` one per candidate or one int for all, ``mean``/``std`` (n,) the
        observation normaliser (default 0 and 1); ``progress`` shows a tqdm bar."""
        episodes = self._map(self._tasks(params, seeds, mean, std, True), progress)
        self.steps_taken += sum(e.length for e in episodes)
        return episodes

    def returns(self, params, seeds, *, mean=None, std=None, progress: bool = False) -> np.ndarray:
        """The returns (K,) of :meth:`evaluate`, without sending the episodes back."""
        results = self._map(self._tasks(params, seeds, mean, std, False), progress)
        self.steps_taken += sum(length for _, length, _ in results)
        return np.array([total for total, _, _ in results])

    def __repr__(self) -> str:
        where = f"{self.workers} workers" if self.workers else "in this process"
        return f"ParallelRollouts({self.name!r}, {where}, policy={self.policy!r})"

"""The environments of notebook 05 by name, all ``dm_env.Environment`` in dm_control's conventions.

``make(name, seed=...)`` returns a ``dm_control.rl.control.Environment``: ``reset()`` and
``step(action)`` give ``dm_env.TimeStep`` s (``step_type``, ``reward``, ``discount``,
``observation``: an ordered dict of arrays), ``action_spec()`` a ``BoundedArray`` and
``observation_spec()`` the shapes. The same code drives all three:

* ``"cartpole/swingup"`` — dm_control's own suite task (``suite.load("cartpole", "swingup")``):
  swing the pole up from hanging and balance it, reward in [0, 1] per step, 1000 steps of
  0.01 s; the warm-up everybody knows (observation 5, action 1);
* ``"franka/reach"`` — :mod:`labkit.rl.franka_reach`: bring the hand to a random target with
  joint-velocity actions, reward −distance (observation 17, action 7);
* ``"quadruped/walk"`` — :mod:`labkit.rl.quadruped_walk`: walk forward at a commanded speed
  with residual joint targets on the stand pose, a fall ends the episode (observation 36 with
  the gait clock, action 12).

``seed`` is dm_control's ``random`` argument: the task draws every episode's start (and
target) from one ``numpy.random.RandomState(seed)``, so two environments made with the same
seed give the same sequence of episodes, and ``seed=None`` a fresh one each time.
"""

from __future__ import annotations

import inspect

import dm_env
from dm_control import suite

from labkit.rl.franka_reach import reach
from labkit.rl.quadruped_walk import walk
from labkit.validation import whole

__all__ = ["ENVIRONMENTS", "make"]

#: the names :func:`make` knows
ENVIRONMENTS = ("cartpole/swingup", "franka/reach", "quadruped/walk")


def make(name: str, seed: int | None = None, **options) -> dm_env.Environment:
    """The environment ``name`` (one of :data:`ENVIRONMENTS`), seeded with ``seed``.

    ``options`` go to the task: ``time_limit`` (seconds) for all three; for
    ``"franka/reach"`` also ``control_timestep``; for ``"quadruped/walk"`` also
    ``control_timestep``, ``command`` (m/s), ``gait_clock`` (bool), ``fall_penalty`` and
    ``action_cost`` (see :func:`labkit.rl.quadruped_walk.walk`).
    """
    if name not in ENVIRONMENTS:
        raise ValueError(f"unknown environment {name!r}; valid names: {', '.join(ENVIRONMENTS)}")
    if seed is not None:
        seed = whole(seed, "seed (or None)", 0)
    valid = _OPTIONS[name]
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown options {', '.join(unknown)} for {name}; valid options: {', '.join(valid)}"
        )
    if name == "cartpole/swingup":
        return suite.load("cartpole", "swingup", task_kwargs={"random": seed, **options})
    factory = reach if name == "franka/reach" else walk
    return factory(random=seed, **options)


def _task_options(factory) -> tuple[str, ...]:
    names = inspect.signature(factory).parameters
    return tuple(n for n in names if n not in ("random", "environment_kwargs"))


_OPTIONS = {
    "cartpole/swingup": ("time_limit",),
    "franka/reach": _task_options(reach),
    "quadruped/walk": _task_options(walk),
}

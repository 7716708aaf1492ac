"""Pictures of notebook 05: learning curves and videos of episodes.

* :func:`plot_curves` — learning curves (mean return per iteration) of several runs, or
  mean ± standard deviation over seeds when a label holds several curves;
* :func:`episode_video` — frames of one episode of a trained policy, re-run in this process
  from its seed and drawn by :func:`labkit.viz.render.render_trajectory`.

They need the ``lab`` extra: ``import labkit.rl`` never imports them, a notebook
does (``from labkit.rl import views``).
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from labkit.rl.environments import make
from labkit.rl.rollouts import flatten_observation, observation_size, reseed
from labkit.rl.training import Training
from labkit.viz.cameras import WORKSPACE_CAMERA, Camera, look_at

__all__ = ["episode_video", "plot_curves"]


def plot_curves(curves: Mapping[str, np.ndarray], ax: Axes | None = None, xlabel="iteration"):
    """One line per label: a curve (k,), or curves (s, k) of s seeds drawn as their mean with
    a band of ± one standard deviation."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3))
    for label, values in curves.items():
        values = np.atleast_2d(np.asarray(values, dtype=float))
        steps = np.arange(1, values.shape[1] + 1)
        mean = values.mean(axis=0)
        (line,) = ax.plot(
            steps, mean, label=label if len(values) == 1 else f"{label} ({len(values)} seeds)"
        )
        if len(values) > 1:
            spread = values.std(axis=0)
            ax.fill_between(steps, mean - spread, mean + spread, color=line.get_color(), alpha=0.2)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("mean return")
    ax.legend()
    return ax


def episode_video(
    training: Training,
    seed: int,
    *,
    camera: Camera = None,
    width: int = 320,
    height: int = 240,
    fps: float = 25,
    **env_options,
) -> np.ndarray:
    """Frames (N, height, width, 3) of the episode of ``training``'s policy from ``seed``,
    played in real time (the environment's control step between rows). Unless ``camera`` says
    otherwise the cartpole is seen by its ``"fixed"`` camera, the Franka from the front left
    of its workspace (:data:`labkit.viz.cameras.WORKSPACE_CAMERA`) and the quadruped by the
    free camera that follows it."""
    from labkit.viz.render import render_trajectory

    if not isinstance(training, Training):
        raise TypeError(f"training must be a Training, got {type(training).__name__}")
    env = make(training.environment, **env_options)
    policy = training.policy(observation_size(env), int(env.action_spec().shape[0]))
    spec = env.action_spec()
    reseed(env, int(seed))
    step = env.reset()
    physics = env.physics
    rows = [physics.data.qpos.copy()]
    while not step.last():
        action = np.clip(policy(flatten_observation(step.observation)), spec.minimum, spec.maximum)
        step = env.step(action)
        rows.append(physics.data.qpos.copy())
    if camera is None and training.environment == "cartpole/swingup":
        camera = "fixed"
    elif camera is None and training.environment == "franka/reach":
        camera = look_at(*WORKSPACE_CAMERA)
    return render_trajectory(
        physics.model.ptr,
        np.array(rows),
        data=physics.data.ptr,
        dt=env.control_timestep(),
        fps=fps,
        camera=camera,
        width=width,
        height=height,
    )

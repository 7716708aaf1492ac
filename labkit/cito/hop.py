"""A hop of the single rigid body, stepped two ways: by a time step and by MuJoCo's free body.

The four feet push straight up with ``push`` × the weight for ``push_time`` s, then let go;
the body rises and flies. :func:`hop` steps it with a given step function (the exercise
``srb_step``) and replays the same forces on :func:`~labkit.cito.free_body_response`, so
that the notebook can draw both CoM heights on one plot.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from labkit.cito.free_body import free_body_response
from labkit.cito.model import SrbModel

__all__ = ["Hop", "hop"]


@dataclass(frozen=True)
class Hop:
    """CoM heights (m): ``times`` (k + 1,) and ``heights`` by the step function,
    ``engine_times`` and ``engine_heights`` by MuJoCo's free body."""

    times: np.ndarray
    heights: np.ndarray
    engine_times: np.ndarray
    engine_heights: np.ndarray


def hop(
    step: Callable,
    model: SrbModel,
    *,
    push: float = 1.6,
    push_time: float = 0.25,
    duration: float = 0.6,
    dt: float = 0.01,
) -> Hop:
    """The hop of the module docstring from ``model.stand_state()``, ``step(model, x, u, dt)``
    called every ``dt`` s for ``duration`` s."""
    if not isinstance(model, SrbModel):
        raise TypeError(f"model must be an SrbModel, got {type(model).__name__}")
    steps, pushing = int(round(duration / dt)), int(round(push_time / dt))
    lift = push * model.weight / 4
    x = model.stand_state()
    start = x.copy()
    heights = [x[2]]
    for k in range(steps):
        u = np.zeros(24)
        if k < pushing:
            u[[2, 5, 8, 11]] = lift
        x = np.asarray(step(model, x, u, dt), dtype=float).reshape(-1)
        heights.append(x[2])
    up = np.zeros((4, 3))
    up[:, 2] = lift
    pushed = free_body_response(model, start[:12], up, start[12:24].reshape(4, 3), pushing * dt)
    flight = free_body_response(
        model, pushed[-1], np.zeros((1, 3)), pushed[-1:, :3], (steps - pushing) * dt
    )
    engine = np.concatenate([pushed[:, 2], flight[1:, 2]])
    return Hop(
        times=dt * np.arange(steps + 1),
        heights=np.array(heights),
        engine_times=np.linspace(0.0, steps * dt, len(engine)),
        engine_heights=engine,
    )

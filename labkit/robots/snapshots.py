"""Snapshots of robots: how the robot was loaded, plus its current state.

Pickling an :class:`~labkit.FrankaArm` the default way copies the compiled
model (5.5 MB, mostly the skybox texture) and two ``MjData``. A robot made by
``load_arm``/``load_quadruped`` instead remembers its :class:`Recipe` (loader,
scene, obstacles, actuation), and pickles as that recipe plus :func:`state`:
the simulation state of ``data`` and the model fields a test may change
(``opt.timestep``, ``opt.gravity``, body and geom poses, sizes and masses).
Attributes set on the robot after loading (e.g. a test replacing a method)
travel along. Unpickling loads the scene again (a few milliseconds) and
applies the state, then ``mj_forward``.

:mod:`labkit.robots.base` registers these pieces as the robots' simulated type
(:func:`labkit.returns.register_simulated_type`): the grader keeps one copy of a robot in
the student worker through them and sends only its state on every call.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

__all__ = [
    "DATA_FIELDS",
    "MODEL_FIELDS",
    "Recipe",
    "apply_state",
    "build",
    "extras",
    "rebuild",
    "reduce",
    "same_state",
    "state",
]

#: ``MjData`` fields that make up the simulation state
DATA_FIELDS = (
    "qpos",
    "qvel",
    "act",
    "ctrl",
    "qfrc_applied",
    "xfrc_applied",
    "mocap_pos",
    "mocap_quat",
    "qacc_warmstart",
)
#: ``MjModel`` fields a test might change (the rest are fixed by the recipe)
MODEL_FIELDS = (
    "body_pos",
    "body_quat",
    "body_mass",
    "geom_pos",
    "geom_quat",
    "geom_size",
)


@dataclass(frozen=True)
class Recipe:
    """How a robot was loaded: ``loader(scene, obstacles, actuation)`` in ``module``."""

    module: str
    loader: str
    scene: str
    obstacles: tuple
    actuation: str
    #: the attribute names the robot had right after loading
    keys: frozenset[str]

    def load(self):
        import importlib

        return getattr(importlib.import_module(self.module), self.loader)(
            self.scene, self.obstacles, self.actuation
        )


def remember(robot, loader, scene: str, obstacles, actuation: str):
    """Record on ``robot`` that ``loader(scene, obstacles, actuation)`` made it; return it."""
    robot._recipe = Recipe(
        loader.__module__,
        loader.__name__,
        scene,
        tuple(obstacles),
        actuation,
        frozenset(vars(robot)),
    )
    return robot


_views: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _arrays(robot) -> list[np.ndarray]:
    """The state arrays of ``robot`` (views into its MjData/MjModel, cached per robot)."""
    data, model = robot.data, robot.model
    cached = _views.get(robot)
    if cached is not None and cached[0] is data and cached[1] is model:
        return cached[2]
    arrays = [
        *(getattr(data, name) for name in DATA_FIELDS),
        *(getattr(model, name) for name in MODEL_FIELDS),
        model.opt.gravity,
    ]
    _views[robot] = (data, model, arrays)
    return arrays


def state(robot) -> dict[str, Any]:
    """The simulation state of ``robot.data`` and the changeable model fields, packed
    into one float array (cheap to pickle)."""
    arrays = _arrays(robot)
    return {
        "vector": np.concatenate([a.ravel() for a in arrays]),
        "time": float(robot.data.time),
        "timestep": float(robot.model.opt.timestep),
    }


def apply_state(robot, saved: dict[str, Any]) -> None:
    """Put ``saved`` (from :func:`state`) into ``robot`` and run ``mj_forward``."""
    vector = np.asarray(saved["vector"], dtype=float)
    arrays = _arrays(robot)
    if vector.size != sum(a.size for a in arrays):
        raise ValueError("the saved state does not fit this robot's model")
    start = 0
    for array in arrays:
        array[...] = vector[start : start + array.size].reshape(array.shape)
        start += array.size
    robot.data.time = saved["time"]
    robot.model.opt.timestep = saved["timestep"]
    mujoco.mj_forward(robot.model, robot.data)


def same_state(a: dict[str, Any] | None, b: dict[str, Any] | None) -> bool:
    """Whether two :func:`state` results are equal."""
    if a is None or b is None:
        return a is b
    return (
        a["time"] == b["time"]
        and a["timestep"] == b["timestep"]
        and a["vector"].shape == b["vector"].shape
        and bool(np.array_equal(a["vector"], b["vector"]))
    )


def extras(robot) -> dict[str, Any]:
    """Attributes set on ``robot`` after it was loaded (empty without a recipe)."""
    recipe = getattr(robot, "_recipe", None)
    if recipe is None:
        return {}
    return {k: v for k, v in vars(robot).items() if k not in recipe.keys and k != "_recipe"}


def rebuild(cls, recipe: Recipe | None, model, saved: dict[str, Any], added: dict[str, Any]):
    """The robot that :func:`reduce` pickled."""
    if recipe is not None:
        robot = recipe.load()
    else:
        robot = cls(model)
    apply_state(robot, saved)
    vars(robot).update(added or {})
    return robot


def build(robot) -> tuple:
    """What a copy of ``robot`` is built from: ``(recipe, None)``, or ``(None, model)`` for a
    robot made without a loader."""
    recipe = getattr(robot, "_recipe", None)
    return recipe, None if recipe is not None else robot.model


def reduce(robot) -> tuple:
    """``__reduce__`` of a robot: the recipe (or, without one, the model) and the state."""
    return rebuild, (type(robot), *build(robot), state(robot), extras(robot))

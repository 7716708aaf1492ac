"""Where the robots and scenes live, and how a scene is composed.

Every model file is in ``models/`` at the top of the repository (one obvious
place per robot, as constants below). A *scene* is a robot plus an
environment file from ``models/scenes/``: the two MJCF files are merged with
MJCF ``<include>`` (the robot comes first, so its ``<compiler>`` and
``<option>`` apply), and obstacles can then be added from Python to the
resulting :class:`mujoco.MjSpec` before it is compiled.

Collision groups used throughout the lab: robot geoms have ``contype=1
conaffinity=1``; environment geoms ``contype=2 conaffinity=1``. The robot thus
collides with itself and with the world, while static world geoms never
produce contacts with each other.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from labkit.validation import as_array, positive

__all__ = [
    "MODELS_DIR",
    "FRANKA_XML",
    "FRANKA_TORQUE_XML",
    "QUADRUPED_XML",
    "QUADRUPED_TORQUE_XML",
    "SCENES_DIR",
    "ROBOTS",
    "SCENES",
    "Box",
    "Sphere",
    "Capsule",
    "Obstacle",
    "ENV_CONTYPE",
    "ENV_CONAFFINITY",
    "scene_spec",
    "add_obstacle",
    "robot_xml",
]

MODELS_DIR = Path(os.environ.get("LABKIT_MODELS", Path(__file__).resolve().parents[2] / "models"))
FRANKA_XML = MODELS_DIR / "franka" / "panda.xml"
FRANKA_TORQUE_XML = MODELS_DIR / "franka" / "panda_torque.xml"
QUADRUPED_XML = MODELS_DIR / "quadruped" / "quadruped.xml"
QUADRUPED_TORQUE_XML = MODELS_DIR / "quadruped" / "quadruped_torque.xml"
SCENES_DIR = MODELS_DIR / "scenes"

#: robot name -> actuation variant -> MJCF file
ROBOTS: dict[str, dict[str, Path]] = {
    "franka": {"position": FRANKA_XML, "torque": FRANKA_TORQUE_XML},
    "quadruped": {"position": QUADRUPED_XML, "torque": QUADRUPED_TORQUE_XML},
}

#: robot name -> the scenes made for it (files ``models/scenes/<name>.xml``)
SCENES: dict[str, tuple[str, ...]] = {
    "franka": ("empty", "table", "table_clutter", "shelf", "narrow_passage", "moving_obstacle"),
    "quadruped": ("flat", "box", "steps"),
}

ENV_CONTYPE = 2
ENV_CONAFFINITY = 1


@dataclass(frozen=True)
class Box:
    """An axis-aligned (or rotated, ``quat`` = w x y z) box; ``size`` holds half-extents."""

    pos: Sequence[float]
    size: Sequence[float]
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    name: str | None = None
    moving: bool = False
    rgba: Sequence[float] = (0.85, 0.35, 0.25, 1.0)


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` centred at ``pos``."""

    pos: Sequence[float]
    radius: float
    name: str | None = None
    moving: bool = False
    rgba: Sequence[float] = (0.85, 0.35, 0.25, 1.0)


@dataclass(frozen=True)
class Capsule:
    """A capsule of ``radius`` around the segment ``start``–``end``."""

    start: Sequence[float]
    end: Sequence[float]
    radius: float
    name: str | None = None
    moving: bool = False
    rgba: Sequence[float] = (0.85, 0.35, 0.25, 1.0)


Obstacle = Box | Sphere | Capsule


def robot_xml(robot: str, actuation: str = "position") -> Path:
    """The MJCF file of ``robot`` with the given actuation variant."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; valid robots: {', '.join(ROBOTS)}")
    variants = ROBOTS[robot]
    if actuation not in variants:
        raise ValueError(
            f"unknown actuation {actuation!r} for {robot}; valid: {', '.join(variants)}"
        )
    return variants[actuation]


def scene_spec(
    robot: str,
    scene: str,
    obstacles: Sequence[Obstacle] = (),
    actuation: str = "position",
) -> mujoco.MjSpec:
    """An editable spec of ``robot`` in ``scene`` with extra ``obstacles``.

    Obstacles without a name are called ``obstacle_0``, ``obstacle_1``, ... in
    the order given. A ``moving`` obstacle becomes a mocap body of the same
    name, to be moved by writing ``data.mocap_pos``.
    """
    xml_path = robot_xml(robot, actuation)
    if scene not in SCENES[robot]:
        raise ValueError(
            f"unknown scene {scene!r} for the {robot}; valid scenes: {', '.join(SCENES[robot])}"
        )
    # MuJoCo resolves nested includes by file name from this dictionary, so the
    # robot and scene folders must not share a file name.
    include = {path.name: path.read_bytes() for path in xml_path.parent.glob("*.xml")}
    include.update({path.name: path.read_bytes() for path in SCENES_DIR.glob("*.xml")})
    wrapper = (
        f'<mujoco model="{robot}_{scene}">'
        f'<include file="{xml_path.name}"/><include file="{scene}.xml"/></mujoco>'
    )
    spec = mujoco.MjSpec.from_string(wrapper, include=include)
    for index, obstacle in enumerate(obstacles):
        add_obstacle(spec, obstacle, obstacle.name or f"obstacle_{index}")
    return spec


def add_obstacle(spec: mujoco.MjSpec, obstacle: Obstacle, name: str) -> mujoco.MjsGeom:
    """Add ``obstacle`` to ``spec`` as a geom called ``name`` (in a mocap body if moving)."""
    existing = {geom.name for geom in spec.geoms} | {body.name for body in spec.bodies}
    if name in existing:
        raise ValueError(
            f"an element called {name!r} already exists in the scene; pick another name"
        )
    if isinstance(obstacle, Box):
        size = as_array(obstacle.size, "Box.size", (3,))
        if np.any(size <= 0):
            raise ValueError(f"Box.size must be positive, got {obstacle.size!r}")
        geom_kwargs = dict(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=size,
            quat=as_array(obstacle.quat, "Box.quat", (4,)),
        )
        pos = as_array(obstacle.pos, "Box.pos", (3,))
    elif isinstance(obstacle, Sphere):
        radius = positive(obstacle.radius, "Sphere.radius")
        geom_kwargs = dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0.0, 0.0])
        pos = as_array(obstacle.pos, "Sphere.pos", (3,))
    elif isinstance(obstacle, Capsule):
        start = as_array(obstacle.start, "Capsule.start", (3,))
        end = as_array(obstacle.end, "Capsule.end", (3,))
        radius = positive(obstacle.radius, "Capsule.radius")
        # fromto fixes the geom's placement, relative to the body it belongs to.
        pos = (start + end) / 2 if obstacle.moving else np.zeros(3)
        geom_kwargs = dict(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=np.concatenate([start - pos, end - pos]),
            size=[radius, 0.0, 0.0],
        )
    else:
        raise TypeError(
            f"an obstacle must be a labkit.Box, Sphere or Capsule, got {type(obstacle).__name__}"
        )
    common = dict(
        name=name,
        rgba=as_array(obstacle.rgba, "rgba", (4,)),
        contype=ENV_CONTYPE,
        conaffinity=ENV_CONAFFINITY,
        **geom_kwargs,
    )
    if obstacle.moving:
        body = spec.worldbody.add_body(name=name, mocap=True, pos=pos)
        return body.add_geom(**common)
    if isinstance(obstacle, Capsule):
        return spec.worldbody.add_geom(**common)
    return spec.worldbody.add_geom(pos=pos, **common)

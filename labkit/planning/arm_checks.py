"""The arm's collision checks for planning: the sphere model of its scene (shared by every arm
with the same geometry), its certified segments, and MuJoCo's
penetration test for the path checker (see :meth:`PlanningProblem.from_arm
<labkit.planning.problem.PlanningProblem.from_arm>`, whose ``checker`` picks them:
:func:`collision_tests`)."""

from __future__ import annotations

import hashlib
import math
from collections import OrderedDict
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from labkit.geometry.arm_model import ArmSphereModel

if TYPE_CHECKING:
    from labkit.robots.arm import FrankaArm

__all__ = ["SphereChecker", "collision_tests", "penetrates", "sphere_model"]


def penetrates(arm: FrankaArm, depth: float, qs: np.ndarray) -> np.ndarray:
    """Flags (N,): some contact of the arm at ``q`` penetrates deeper than ``depth``."""
    return np.array([any(d < -depth for _, _, d in arm.contacts(q)) for q in qs], dtype=bool)


#: sphere models by scene geometry: built once each (0.15 s; 8.6 MB with its distance grid)
_SPHERE_MODELS: OrderedDict[str, ArmSphereModel] = OrderedDict()
_SPHERE_MODELS_KEPT = 8


def _scene_key(arm: FrankaArm) -> str:
    """A digest of everything the sphere model reads: the model's geometry and the poses of
    moving obstacles and fingers in ``arm.data``."""
    model, data = arm.model, arm.data
    digest = hashlib.sha1()
    for array in (
        model.geom_type,
        model.geom_size,
        model.geom_pos,
        model.geom_quat,
        model.geom_contype,
        model.geom_conaffinity,
        model.body_pos,
        model.body_quat,
        data.mocap_pos,
        data.mocap_quat,
    ):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def sphere_model(arm: FrankaArm) -> ArmSphereModel:
    """The :class:`~labkit.geometry.arm_model.ArmSphereModel` of ``arm``'s scene as it is now,
    shared by every arm with the same geometry (built on first use)."""
    key = _scene_key(arm)
    model = _SPHERE_MODELS.get(key)
    if model is None:
        model = _SPHERE_MODELS[key] = ArmSphereModel.from_arm(arm)
        while len(_SPHERE_MODELS) > _SPHERE_MODELS_KEPT:
            _SPHERE_MODELS.popitem(last=False)
    else:
        _SPHERE_MODELS.move_to_end(key)
    return model


class SphereChecker:
    """The checks of an arm problem under its sphere model (see ``PlanningProblem.from_arm``):
    configurations and certified segments, in the model's compiled passes (about 1.5 µs a
    configuration in a batch, 5 µs for one; MuJoCo's own test costs about 5-12 µs).

    Pickles as the arm alone: the model is looked up again (:func:`sphere_model`) on the
    other side, so a problem sent to the student worker costs kilobytes, not megabytes.
    """

    def __init__(self, arm: FrankaArm, resolution: float):
        self.arm, self.resolution = arm, resolution
        self._model: ArmSphereModel | None = None

    def __getstate__(self) -> dict:
        return {"arm": self.arm, "resolution": self.resolution, "_model": None}

    @property
    def model(self) -> ArmSphereModel:
        if self._model is None:
            self._model = sphere_model(self.arm)
        return self._model

    def collisions(self, qs: np.ndarray) -> np.ndarray:
        return self.model.in_collision_batch(qs)

    def first_collision(self, qs: np.ndarray) -> int:
        return self.model.first_collision(qs)

    def edge(self, q_a: np.ndarray, q_b: np.ndarray) -> tuple[bool, int]:
        """Whether the segment ``q_a → q_b`` (validated by the problem) is certified free."""
        # resolution is Euclidean in the problem, max-norm in the model: the same or finer
        return self.model._edge_free_unchecked(q_a, q_b, self.resolution, 1e-4)

    def reason(self, q: np.ndarray) -> str:
        """Why the spheres reject ``q``: the obstacles they touch, and ``link–link`` for self
        pairs."""
        model = self.model
        clearance = model.clearance(q[None])
        names = model.arm.model.geom
        found = {
            f"{names(int(model.spheres.geom[i])).name}–"
            f"{model.obstacles.names[int(clearance.nearest[0, i])]}"
            for i in np.flatnonzero(clearance.obstacle[0] <= 0)
        }
        for a, b in model.pairs[clearance.self_pairs[0] <= 0]:
            geoms = sorted(names(int(model.spheres.geom[k])).name for k in (a, b))
            found.add("–".join(geoms))
        touching = sorted(found) or ["nothing (a numerical edge case)"]
        return "within the safety spheres (2 mm) of " + ", ".join(touching)


#: what PlanningProblem.from_arm can check with
_ARM_CHECKERS = ("spheres", "mujoco")


def collision_tests(
    arm: FrankaArm, resolution: float, checker: str, depth_tolerance: float
) -> dict[str, object]:
    """The collision tests of an arm problem under ``checker`` (``"spheres"`` or ``"mujoco"``),
    as the keyword arguments of :class:`~labkit.planning.problem.PlanningProblem`:
    ``collision_batch`` and ``first_collision`` (MuJoCo's contacts for ``"mujoco"``; a
    :class:`SphereChecker` for ``"spheres"``, with its certified ``edge_check`` and its
    ``collision_reason``) and ``exact_collision_batch``, MuJoCo's contacts deeper than
    ``depth_tolerance`` (:func:`penetrates`) for the path checker."""
    if checker not in _ARM_CHECKERS:
        raise ValueError(f"unknown checker {checker!r}; valid checkers: {', '.join(_ARM_CHECKERS)}")
    depth_tolerance = float(depth_tolerance)
    if not (math.isfinite(depth_tolerance) and depth_tolerance >= 0):
        raise ValueError(f"depth_tolerance must be >= 0 metres, got {depth_tolerance!r}")
    exact = partial(penetrates, arm, depth_tolerance)
    if checker == "mujoco":
        return {
            "collision_batch": arm.in_collision_batch,
            "exact_collision_batch": exact,
            "first_collision": arm._first_collision_unchecked,  # edge points are made here
        }
    spheres = SphereChecker(arm, float(resolution))
    return {
        "collision_batch": spheres.collisions,
        "exact_collision_batch": exact,
        "first_collision": spheres.first_collision,
        "edge_check": spheres.edge,
        "collision_reason": spheres.reason,
    }

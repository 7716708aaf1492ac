"""The arm's collision checks for planning: the sphere model of its scene (shared by every arm
with the same geometry), certified segments with MuJoCo rejecting first, and MuJoCo's
penetration test for the path checker (see :meth:`PlanningProblem.from_arm
<labkit.planning.problem.PlanningProblem.from_arm>`)."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import TYPE_CHECKING

import numpy as np

from labkit.geometry.arm_model import ArmSphereModel

if TYPE_CHECKING:
    from labkit.robots.arm import FrankaArm

__all__ = ["SphereChecker", "penetrates", "sphere_model"]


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
    """The checks of an arm problem under its sphere model (see ``PlanningProblem.from_arm``).

    MuJoCo answers first where it can: a configuration in contact for MuJoCo is in
    collision for the spheres too (they cover the geoms), so MuJoCo's test at the
    segment's sample points (about 12 µs each, stopping at the first contact) rejects
    most bad segments before the sphere model (a few hundred µs per call in numpy)
    certifies the rest. The answers are the sphere model's either way; only their cost
    changes (RRT-Connect on the notebook queries: 1.5–2× faster than spheres alone).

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
        flags = self.arm.in_collision_batch(qs)
        if not flags.all():
            flags[~flags] = self.model.in_collision_batch(qs[~flags])
        return flags

    def first_collision(self, qs: np.ndarray) -> int:
        hit = self.arm._first_collision_unchecked(qs)  # qs: validated float rows
        candidates = qs if hit < 0 else qs[:hit]
        if len(candidates):
            sphere_hit = self.model.first_collision(candidates)
            if sphere_hit >= 0:
                return sphere_hit
        return hit

    def edge(self, points: np.ndarray) -> tuple[bool, int]:
        """Whether the segment from ``points[0]`` to ``points[1]`` is free: MuJoCo at its
        sample ``points`` (ends first), then the sphere model's certificate."""
        hit = self.arm._first_collision_unchecked(points)
        if hit >= 0:
            return False, hit + 1
        # resolution is Euclidean in the problem, max-norm in the model: the same or finer
        check = self.model.edge_free(points[0], points[1], resolution=self.resolution)
        return check.free, len(points) + check.checked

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

"""The environment of the sphere model: obstacles as rounded boxes, and their distance grid.

:class:`Obstacles` holds the environment geoms of a scene (boxes, spheres, capsules, the
floor plane) as one kind, rounded boxes, so that one vectorised signed distance function
serves them all.

**The grid.** Environment distances of a batch go through a grid: at each node ``v``
(spacing ``h``, 4 cm in :class:`~labkit.geometry.arm_model.ArmSphereModel`) the signed
distance ``φ₁(v)`` to the nearest obstacle (whose index it keeps) and ``φ₂(v)`` to the
second nearest. The distance of a union is 1-Lipschitz and a point ``x`` is within
``e = (√3/2) h`` of its nearest node, so ``φ(x) ≥ φ₁(v) − e`` for every obstacle and
``φ(x) ≥ φ₂(v) − e`` for every obstacle but the nearest: one look-up bounds a sphere's
clearance from below, and one exact sphere–obstacle distance makes it exact. The model
makes the grid cover every position a sphere can reach at any configuration (a bound along
the chain), so no look-up falls outside it.

:func:`configurations_near_obstacles` draws the configurations where a conservative model
is most likely to be wrong: near contact, as MuJoCo measures it.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.geometry.distance import point_box_sdf

__all__ = ["Obstacles", "configurations_near_obstacles"]

#: half-size (m) of the box that stands in for a plane's half-space (see Obstacles)
_PLANE_HALF = 100.0


@dataclass(frozen=True, eq=False)
class Obstacles:
    """O environment geoms as rounded boxes: centre ``pos`` (O, 3), axes the columns of
    ``rot`` (O, 3, 3), half-sizes ``half`` (O, 3), grown by ``rounding`` (O,).

    A box has zero rounding, a sphere zero half-sizes and rounding its radius, a
    capsule half-sizes ``(0, 0, half length)``. A plane (MuJoCo: the solid
    half-space ``z ≤ 0`` of its frame) is the box of half-size 100 m behind it: for
    every point within 100 m of the plane's origin its distance is the plane's,
    to rounding (1e-14 m), and the arm reaches 1.3 m.
    """

    geoms: np.ndarray
    names: tuple[str, ...]
    pos: np.ndarray
    rot: np.ndarray
    half: np.ndarray
    rounding: np.ndarray

    def __len__(self) -> int:
        return len(self.geoms)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, data: mujoco.MjData, geoms) -> Obstacles:
        """The geoms ``geoms`` at their pose in ``data`` (``mj_kinematics`` done)."""
        pos, rot, half, rounding = [], [], [], []
        for g in geoms:
            kind, size = int(model.geom_type[g]), model.geom_size[g]
            x, r = data.geom_xpos[g].copy(), data.geom_xmat[g].reshape(3, 3).copy()
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                h, rho = size.copy(), 0.0
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                h, rho = np.zeros(3), float(size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                h, rho = np.array([0.0, 0.0, size[1]]), float(size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_PLANE:
                h, rho = np.full(3, _PLANE_HALF), 0.0
                x = x - _PLANE_HALF * r[:, 2]
            else:
                raise ValueError(
                    f"obstacle geom {model.geom(int(g)).name!r} has a type the sphere model cannot "
                    "check; supported: box, sphere, capsule, plane"
                )
            pos.append(x)
            rot.append(r)
            half.append(h)
            rounding.append(rho)
        n = len(pos)
        return cls(
            geoms=np.array(geoms, dtype=int),
            names=tuple(model.geom(int(g)).name for g in geoms),
            pos=np.array(pos).reshape(n, 3),
            rot=np.array(rot).reshape(n, 3, 3),
            half=np.array(half).reshape(n, 3),
            rounding=np.array(rounding).reshape(n),
        )

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Signed distance functions (..., O) of every obstacle at ``points`` (..., 3)."""
        local = np.einsum("...j,ojk->...ok", points, self.rot) - np.einsum(
            "oj,ojk->ok", self.pos, self.rot
        )
        return point_box_sdf(local, self.half) - self.rounding


class _Grid:
    """Lower bounds of the obstacles' signed distance on a regular grid (module docstring).

    ``first`` and ``second`` hold ``φ₁(v) − e`` and ``φ₂(v) − e`` (float32, rounded
    down), ``nearest`` the index of the nearest obstacle.
    """

    def __init__(self, obstacles: Obstacles, lower: np.ndarray, upper: np.ndarray, step: float):
        self.step = float(step)
        self.error = math.sqrt(3.0) / 2.0 * self.step + 1e-9
        counts = np.ceil((upper - lower) / self.step).astype(int) + 1
        self.origin = lower
        self.shape = tuple(int(c) for c in counts)
        self.strides = np.array([counts[1] * counts[2], counts[2], 1], dtype=np.intp)
        # index = floor((x - origin) / h + 1/2): the nearest node
        self.scale = 1.0 / self.step
        self.shift = 0.5 - lower * self.scale
        axes = [lower[k] + self.step * np.arange(counts[k]) for k in range(3)]
        first = np.full(self.shape, np.inf)
        second = np.full(self.shape, np.inf)
        nearest = np.zeros(self.shape, dtype=np.int32)
        for o in range(len(obstacles)):
            phi = _grid_sdf(obstacles, o, axes)
            closer = phi < first
            np.copyto(second, np.where(closer, first, np.minimum(second, phi)))
            np.copyto(nearest, o, where=closer)
            np.copyto(first, phi, where=closer)
        self.first = _round_down(first - self.error).ravel()
        self.second = _round_down(second - self.error).ravel()
        # the smallest integer type that holds an obstacle index: less memory to look up
        self.nearest = nearest.ravel().astype(np.min_scalar_type(max(len(obstacles) - 1, 0)))
        self.lower, self.upper = lower, lower + self.step * (counts - 1)


def _round_down(values: np.ndarray) -> np.ndarray:
    """``values`` as float32, never above the float64 value (inf stays inf)."""
    low = values.astype(np.float32)
    above = low.astype(float) > values
    low[above] = np.nextafter(low[above], np.float32(-np.inf))
    return low


def _grid_sdf(obstacles: Obstacles, o: int, axes: list[np.ndarray]) -> np.ndarray:
    """Signed distance function of obstacle ``o`` at every node of the grid ``axes``."""
    rot, pos, half = obstacles.rot[o], obstacles.pos[o], obstacles.half[o]
    if np.array_equal(np.abs(rot), np.eye(3)):
        # axis-aligned: q_k depends on coordinate k only (separable, ~7 passes over the grid)
        q = [np.abs(axes[k] - pos[k]) - half[k] for k in range(3)]
        out = [np.maximum(qk, 0.0) ** 2 for qk in q]
        outside = np.sqrt(out[0][:, None, None] + out[1][None, :, None] + out[2][None, None, :])
        inside = np.maximum(
            np.maximum(q[0][:, None, None], q[1][None, :, None]), q[2][None, None, :]
        )
        return outside + np.minimum(inside, 0.0) - obstacles.rounding[o]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    local = (nodes - pos) @ rot
    return point_box_sdf(local, half) - obstacles.rounding[o]


def configurations_near_obstacles(
    arm, count: int, rng: np.random.Generator, within: float = 0.02
) -> np.ndarray:
    """``count`` configurations drawn uniformly within the joint limits and kept when MuJoCo
    finds a robot geom closer than ``within`` (m) to an obstacle (penetrating included).

    MuJoCo reports such pairs as contacts of a copy of the model whose obstacle geoms
    carry the margin ``within``: one kinematics and collision pass per draw (~12 µs),
    instead of a distance query per geom pair. Where a conservative model is most
    likely to be wrong, near contact, is where these configurations are.
    """
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count!r}")
    if not (math.isfinite(within) and within > 0):
        raise ValueError(f"within must be a positive distance in metres, got {within!r}")
    if not len(arm.obstacle_geoms):
        raise ValueError("the scene has no obstacle geoms to be near")
    near_model = copy.copy(arm.model)
    near_model.geom_margin[arm.obstacle_geoms] = within
    data = mujoco.MjData(near_model)
    data.qpos[:] = arm.data.qpos
    if near_model.nmocap:
        data.mocap_pos[:], data.mocap_quat[:] = arm.data.mocap_pos, arm.data.mocap_quat
    obstacles = set(int(g) for g in arm.obstacle_geoms)
    found: list[np.ndarray] = []
    for _ in range(1000):  # 2 million draws at most
        if len(found) >= count:
            break
        for q in rng.uniform(arm.lower, arm.upper, size=(2000, 7)):
            data.qpos[arm.qpos_adr] = q
            mujoco.mj_kinematics(near_model, data)
            mujoco.mj_collision(near_model, data)
            for contact in data.contact[: data.ncon]:
                if contact.dist < within and (
                    int(contact.geom1) in obstacles or int(contact.geom2) in obstacles
                ):
                    found.append(q.copy())
                    break
    if len(found) < count:
        raise ValueError(
            f"found {len(found)} of {count} configurations within {within} m of an obstacle "
            "in 2 million draws; ask for fewer or a larger distance"
        )
    return np.array(found[:count]).reshape(count, 7)

"""Proximity queries for reactive control: every close robot–obstacle pair, its distance,
witness points, distance gradient and point Jacobian, from one kinematics pass.

:func:`closest_points` — for every robot geom and obstacle geom closer than an
influence distance ``Q*``: the signed distance ``D`` (MuJoCo's
``mj_geomDistance``), the witness points, the unit gradient
``∇_p D = (p_robot - p_obstacle) / ‖p_robot - p_obstacle‖`` of the distance with
respect to the robot witness point, and the (3, 7) Jacobian ``J_p(q)`` of that
point (``mj_jac``), so that a force ``f`` there acts on the joints as
``τ = J_pᵀ(q) f``.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import compress

import mujoco
import numpy as np

from labkit.robots.arm import FrankaArm

__all__ = ["Proximity", "closest_points", "robot_link_geoms"]


# ----------------------------------------------------------------- proximity
@dataclass(frozen=True)
class Proximity:
    """Robot–obstacle pairs closer than the influence distance, as arrays over P pairs.

    ``gradient[i]`` is ``∇_p D_i``: the unit vector from the obstacle witness
    point towards the robot witness point (for overlapping geoms, the direction
    that reduces the penetration). ``jacobian[i]`` is the (3, 7) Jacobian of the
    robot witness point as a point fixed on its body, so a repulsive force
    ``f_i`` at that point gives the joint torques ``J_iᵀ f_i``.
    """

    distance: np.ndarray  # (P,)
    robot_point: np.ndarray  # (P, 3)
    obstacle_point: np.ndarray  # (P, 3)
    gradient: np.ndarray  # (P, 3)
    jacobian: np.ndarray  # (P, 3, 7)
    robot_geom: tuple[str, ...]
    obstacle_geom: tuple[str, ...]
    robot_body: tuple[str, ...]
    ee: np.ndarray  # (3,) end-effector position
    ee_jacobian: np.ndarray  # (3, 7) its Jacobian

    def __len__(self) -> int:
        return len(self.distance)


@dataclass
class _Pairs:
    """One selection of (robot geom, obstacle geom) pairs, and the buffers a query on it reuses."""

    robot: np.ndarray  # (P,) geom ids
    obstacle: np.ndarray  # (P,)
    near: _Prefilter  # which pairs may be within reach
    points: np.ndarray  # (P, 6) witness points, written by mj_geomDistance
    jacobians: np.ndarray  # (P, 3, nv) robot witness point Jacobians, written by mj_jac
    # per pair: index, robot id, obstacle id, its row of ``points``, its Jacobian, robot point
    # and robot body — Python ints and ready views, since numpy scalars and new views cost
    # microseconds each in the hot loop
    items: list
    robot_names: list[str]
    obstacle_names: list[str]
    body_names: list[str]


@dataclass
class _Query:
    """What proximity queries on one arm reuse: a private ``MjData``, ids, names and selections."""

    model: mujoco.MjModel
    data: mujoco.MjData
    names: list[str]
    body_names: list[str]
    movable: np.ndarray  # (ngeom,) bool: robot geoms that move with the joints
    obstacle_all: dict[str, int]
    robot_by_name: dict[str, int]
    qpos: np.ndarray  # views into ``data`` (they stay valid): the whole qpos, the arm's part,
    arm_qpos: np.ndarray  # the end effector's position and the arm's columns of its Jacobian
    ee: np.ndarray
    jacp: np.ndarray
    ee_jacobian: np.ndarray
    dofs: slice  # the arm's 7 dofs (a slice: indexing with arm.dof_adr costs microseconds)
    selection: dict = field(default_factory=dict)  # selection key -> _Pairs


_QUERIES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def robot_link_geoms(arm: FrankaArm) -> list[str]:
    """Names of the geoms that move with the arm joints (``link1`` … ``hand``, fingers)."""
    base = arm.model.body("link0").id
    return [
        arm.model.geom(int(g)).name for g in arm.robot_geoms if arm.model.geom_bodyid[g] != base
    ]


def _query(arm: FrankaArm) -> _Query:
    query = _QUERIES.get(arm)
    if query is None:
        model = arm.model
        movable = np.zeros(model.ngeom, dtype=bool)
        movable[[model.geom(name).id for name in robot_link_geoms(arm)]] = True
        names = [model.geom(g).name for g in range(model.ngeom)]
        data = mujoco.MjData(model)
        dof0 = int(arm.dof_adr[0])
        assert np.array_equal(arm.dof_adr, np.arange(dof0, dof0 + 7)), "arm dofs not contiguous"
        dofs = slice(dof0, dof0 + 7)
        jacp = np.zeros((3, model.nv))
        query = _Query(
            model=model,
            data=data,
            names=names,
            body_names=[model.body(b).name for b in range(model.nbody)],
            movable=movable,
            obstacle_all={names[int(g)]: int(g) for g in arm.obstacle_geoms},
            robot_by_name={names[int(g)]: int(g) for g in arm.robot_geoms},
            qpos=data.qpos,
            arm_qpos=data.qpos[arm._qslice],
            ee=data.site_xpos[arm.ee_site],
            jacp=jacp,
            ee_jacobian=jacp[:, dofs],
            dofs=dofs,
        )
        _QUERIES[arm] = query
    return query


def _select(names: Sequence[str] | str | None, pool: dict[str, int], what: str) -> list[int]:
    if isinstance(names, str):
        names = [names]
    unknown = [n for n in names if n not in pool]
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; valid names: {', '.join(pool)}")
    return [pool[n] for n in names]


class _Prefilter:
    """Which pairs may come within reach: the robot geom's bounding sphere against the
    obstacle's world-aligned bounding box, ``dist(c_r, box_o) < r_r + reach``.

    The geoms lie inside those bounds, so a pair that fails the test is farther apart than
    ``reach`` and ``mj_geomDistance`` need not be called. The boxes of static obstacles
    (welded to the world) are computed once; a moving (e.g. mocap) obstacle's box is its
    bounding sphere's, updated every call; planes always pass.
    """

    def __init__(self, model, data, robot: np.ndarray, obstacle: np.ndarray):
        mujoco.mj_kinematics(model, data)  # the static geoms' poses
        rotation = data.geom_xmat[obstacle].reshape(-1, 3, 3)
        aabb = model.geom_aabb[obstacle]  # centre and half sizes in the geom frame
        centre = data.geom_xpos[obstacle] + np.einsum("pij,pj->pi", rotation, aabb[:, :3])
        half = np.einsum("pij,pj->pi", np.abs(rotation), aabb[:, 3:])
        plane = model.geom_type[obstacle] == mujoco.mjtGeom.mjGEOM_PLANE
        half[plane] = np.inf
        self.lower, self.upper = centre - half, centre + half
        static = model.body_weldid[model.geom_bodyid[obstacle]] == 0
        self.moving = np.flatnonzero(~static & ~plane)
        self.moving_geoms = obstacle[self.moving]
        self.moving_radius = model.geom_rbound[self.moving_geoms][:, None]
        self.robot, self.robot_bound = robot, model.geom_rbound[robot]
        self.reach, self.bound2 = math.nan, self.robot_bound

    def __call__(self, data, reach: float) -> list[bool]:
        if reach != self.reach:  # the squared bound, cached for a repeated reach
            self.reach, self.bound2 = reach, (self.robot_bound + reach) ** 2
        if len(self.moving):
            centre = data.geom_xpos[self.moving_geoms]
            self.lower[self.moving] = centre - self.moving_radius
            self.upper[self.moving] = centre + self.moving_radius
        centre = data.geom_xpos.take(self.robot, axis=0)
        gap = np.maximum(self.lower - centre, centre - self.upper)
        np.maximum(gap, 0.0, out=gap)
        return (np.einsum("ij,ij->i", gap, gap) < self.bound2).tolist()


def _pairs(cache: _Query, obstacles, robot_geoms) -> _Pairs:
    """Every chosen (robot geom, obstacle geom) pair (cached per selection)."""
    try:
        key = (
            obstacles if obstacles is None or isinstance(obstacles, str) else tuple(obstacles),
            robot_geoms
            if robot_geoms is None or isinstance(robot_geoms, str)
            else tuple(robot_geoms),
        )
        pairs = cache.selection.get(key)
    except TypeError:  # unhashable names: resolved below, with their error messages
        key, pairs = None, None
    if pairs is None:
        if obstacles is None:
            obstacle_ids = [g for name, g in cache.obstacle_all.items() if name != "floor"]
        else:
            obstacle_ids = _select(obstacles, cache.obstacle_all, "obstacles")
        if robot_geoms is None:
            robot_ids = np.flatnonzero(cache.movable).tolist()
        else:
            robot_ids = _select(robot_geoms, cache.robot_by_name, "robot geoms")
        model = cache.model
        robot = np.array([r for r in robot_ids for _ in obstacle_ids], dtype=int)
        obstacle = np.array([o for _ in robot_ids for o in obstacle_ids], dtype=int)
        points = np.zeros((len(robot), 6))
        jacobians = np.zeros((len(robot), 3, model.nv))
        bodies = model.geom_bodyid[robot].tolist()
        pairs = _Pairs(
            robot=robot,
            obstacle=obstacle,
            near=_Prefilter(model, cache.data, robot, obstacle),
            points=points,
            jacobians=jacobians,
            items=list(
                zip(
                    range(len(robot)),
                    robot.tolist(),
                    obstacle.tolist(),
                    list(points),
                    list(jacobians),
                    list(points[:, :3]),
                    bodies,
                    strict=True,
                )
            ),
            robot_names=[cache.names[r] for r in robot.tolist()],
            obstacle_names=[cache.names[o] for o in obstacle.tolist()],
            body_names=[cache.body_names[b] for b in bodies],
        )
        if key is not None:
            cache.selection[key] = pairs
    return pairs


_EMPTY3 = np.zeros((0, 3))
_EMPTYJ = np.zeros((0, 3, 7))


def closest_points(
    arm: FrankaArm,
    q,
    obstacles: Sequence[str] | str | None = None,
    influence: float = 0.25,
    robot_geoms: Sequence[str] | str | None = None,
) -> Proximity:
    """Every (robot geom, obstacle geom) pair with signed distance ``D < influence`` at ``q``.

    ``obstacles`` names environment geoms (default: all but the floor);
    ``robot_geoms`` names robot geoms (default: those that move,
    :func:`robot_link_geoms`). The mocap (moving) obstacles are where
    ``arm.data.mocap_pos`` puts them (:meth:`FrankaArm.set_obstacle_position`).
    The simulation state ``arm.data`` is not changed. The result also holds
    the end effector's position ``ee`` and (3, 7) Jacobian ``ee_jacobian``.

    How: one ``mj_kinematics`` pass; pairs where the robot geom's bounding
    sphere is farther than ``influence`` from the obstacle's bounding box are
    skipped (one vectorised test); the others get MuJoCo's ``mj_geomDistance``
    (with ``distmax = influence``) and, when closer, the Jacobian of the robot
    witness point from ``mj_jac``. Measured in ``benchmarks/reactive.py``.
    (``mj_collision`` with contact margins would be one call, but it misses
    capsule–box pairs within the margin, e.g. the hand above the table, so it
    is not used.)
    """
    q = arm.check_q(q)
    if not (math.isfinite(influence) and influence > 0):
        raise ValueError(f"influence must be a positive distance in metres, got {influence!r}")
    cache = _query(arm)
    model, data = cache.model, cache.data
    pairs = _pairs(cache, obstacles, robot_geoms)
    cache.qpos[:] = arm.data.qpos
    cache.arm_qpos[:] = q
    if model.nmocap:
        data.mocap_pos[:] = arm.data.mocap_pos
        data.mocap_quat[:] = arm.data.mocap_quat
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)  # the Jacobians need the com-based frames
    mujoco.mj_jacSite(model, data, cache.jacp, None, arm.ee_site)
    ee, ee_jacobian, dofs = cache.ee.copy(), cache.ee_jacobian.copy(), cache.dofs
    if not len(pairs.robot):
        return Proximity(
            np.zeros(0), _EMPTY3, _EMPTY3, _EMPTY3, _EMPTYJ, (), (), (), ee, ee_jacobian
        )
    near = pairs.near(data, influence)
    geom_distance, jac = mujoco.mj_geomDistance, mujoco.mj_jac
    index, measured = [], []
    for i, r, o, row, jacobian, point, body in compress(pairs.items, near):
        d = geom_distance(model, data, r, o, influence, row)
        if d < influence:
            index.append(i)
            measured.append(d)
            jac(model, data, jacobian, None, point, body)
    if not index:
        return Proximity(
            np.zeros(0), _EMPTY3, _EMPTY3, _EMPTY3, _EMPTYJ, (), (), (), ee, ee_jacobian
        )
    distance = np.array(measured)
    found = np.array(index)
    # copies (take is the fast gather): the rows are overwritten by the next query
    points = pairs.points.take(found, axis=0)
    jacobian = pairs.jacobians.take(found, axis=0)[:, :, dofs].copy()
    robot_point, obstacle_point = points[:, :3], points[:, 3:]
    delta = robot_point - obstacle_point
    norm = np.sqrt(np.einsum("ij,ij->i", delta, delta))
    if min(norm.tolist()) < 1e-9:  # (faster than norm.min() for a few pairs)
        small = norm < 1e-9
        sign = np.where(distance >= 0, 1.0, -1.0)
        for i in np.flatnonzero(small):  # touching: use the line between the geom centres
            r, o = pairs.robot[index[i]], pairs.obstacle[index[i]]
            delta[i] = data.geom_xpos[r] - data.geom_xpos[o]
            norm[i], sign[i] = max(float(np.linalg.norm(delta[i])), 1e-12), 1.0
        scale = sign / norm
    else:
        # When the geoms overlap the witness points have crossed: flip to push them apart.
        scale = np.copysign(1.0 / norm, distance)
    delta *= scale[:, None]
    # Proximity(...) without its generated __init__ (one frozen-setattr per field, ~3 µs)
    result = object.__new__(Proximity)
    result.__dict__.update(
        distance=distance,
        robot_point=robot_point,
        obstacle_point=obstacle_point,
        gradient=delta,
        jacobian=jacobian,
        robot_geom=tuple(map(pairs.robot_names.__getitem__, index)),
        obstacle_geom=tuple(map(pairs.obstacle_names.__getitem__, index)),
        robot_body=tuple(map(pairs.body_names.__getitem__, index)),
        ee=ee,
        ee_jacobian=ee_jacobian,
    )
    return result

"""Reactive control on the Franka: proximity queries, a 1 kHz closed loop, and its metrics.

A reactive controller maps the *sensed* state to a command at every control
period (1 ms on the real Franka). This module gives it what it senses and
measures what it does; the potentials and controllers themselves are the
student's (``solutions/potential_fields.py``).

* :func:`closest_points` — for every robot geom and obstacle geom closer than
  an influence distance ``Q*``: the signed distance ``D`` (MuJoCo's
  ``mj_geomDistance``), the witness points, the unit gradient
  ``∇_p D = (p_robot - p_obstacle) / ‖p_robot - p_obstacle‖`` of the distance
  with respect to the robot witness point, and the (3, 7) Jacobian ``J_p(q)``
  of that point (``mj_jac``), so that a force ``f`` there acts on the joints as
  ``τ = J_pᵀ(q) f``. One kinematics pass serves every pair.
* :class:`SinusoidPath` — a known obstacle path ``c + a sin(2π t / T + φ)`` and
  its velocity, for the moving (mocap) obstacle.
* :func:`simulate` — the closed loop: MuJoCo at its 1 kHz time step, the
  controller called every step with ``(t, q, q̇)``; a velocity command is
  integrated into the position servos' reference, a torque command is applied
  directly. The loop measures the clearance itself, with its own ``MjData``,
  so nothing the controller returns is trusted.
* :class:`Run` — what the loop recorded, and the metrics: success (the goal
  reached within a tolerance and a time), minimum clearance over the run, time
  to goal, stall detection (a local minimum: the end effector stopped away from
  the goal).
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import compress

import mujoco
import numpy as np

from labkit.arm import FrankaArm

__all__ = [
    "ACCELERATION_LIMITS",
    "MODES",
    "ClearanceMonitor",
    "Proximity",
    "Run",
    "SinusoidPath",
    "closest_points",
    "detect_stall",
    "inverse_kinematics",
    "robot_link_geoms",
    "simulate",
]

#: the command a controller returns: joint velocities (rad/s) or joint torques (N m)
MODES = ("velocity", "torque")

#: the Franka's joint acceleration limits (rad/s², Franka Control Interface documentation);
#: the real robot rejects velocity commands that change faster
ACCELERATION_LIMITS = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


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


def inverse_kinematics(
    arm: FrankaArm, x_goal, q0=None, iterations: int = 200, damping: float = 1e-2
) -> np.ndarray:
    """Joint angles that put the end effector at ``x_goal`` (position only), from ``q0``.

    Damped least squares, ``q ← clip(q + Jᵀ(J Jᵀ + λ² I)⁻¹ (x_goal - x(q)))``
    within the joint limits; collisions are ignored. For setting up start
    poses, not a controller.
    """
    x_goal = np.asarray(x_goal, dtype=float)
    if x_goal.shape != (3,) or not np.all(np.isfinite(x_goal)):
        raise ValueError(f"x_goal must be 3 finite numbers, got {x_goal!r}")
    q = arm.check_q(arm.home if q0 is None else q0).copy()
    for _ in range(iterations):
        error = x_goal - arm.fk(q)[0]
        if np.linalg.norm(error) < 1e-6:
            break
        jac = arm.jacobian(q)[:3]
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(3), error)
        q = np.clip(q + step, arm.lower, arm.upper)
    return q


# --------------------------------------------------------------- obstacle path
@dataclass(frozen=True)
class SinusoidPath:
    """The path ``p(t) = center + amplitude · sin(2π t / period + phase)`` of a moving obstacle.

    Its velocity is ``ṗ(t) = amplitude · (2π / period) · cos(2π t / period + phase)``.
    """

    center: Sequence[float]
    amplitude: Sequence[float]
    period: float
    phase: float = 0.0

    def __post_init__(self):
        for name in ("center", "amplitude"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"SinusoidPath.{name} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"SinusoidPath.period must be positive seconds, got {self.period!r}")

    def position(self, t: float) -> np.ndarray:
        return self.center + self.amplitude * math.sin(2 * math.pi * t / self.period + self.phase)

    def velocity(self, t: float) -> np.ndarray:
        omega = 2 * math.pi / self.period
        return self.amplitude * omega * math.cos(omega * t + self.phase)


# ------------------------------------------------------------------ clearance
class ClearanceMonitor:
    """The smallest signed distance between the moving robot geoms and chosen obstacles.

    It reads positions from a simulation ``MjData`` but runs the kinematics on
    its own copy, and measures every pair with ``mj_geomDistance`` (pairs that
    are farther apart than ``distmax`` by their bounds are skipped). A
    clearance of ``distmax`` means "at least ``distmax``".
    """

    def __init__(
        self, arm: FrankaArm, obstacles: Sequence[str] | str | None = None, distmax: float = 0.2
    ):
        if not (math.isfinite(distmax) and distmax > 0):
            raise ValueError(f"distmax must be a positive distance, got {distmax!r}")
        pool = {arm.model.geom(int(g)).name: int(g) for g in arm.obstacle_geoms}
        if obstacles is None:
            ids = [g for name, g in pool.items() if name != "floor"]
        else:
            ids = _select(obstacles, pool, "obstacles")
        if not ids:
            raise ValueError("no obstacles to measure the clearance to")
        robot_ids = [arm.model.geom(name).id for name in robot_link_geoms(arm)]
        model = arm.model
        self.robot = np.array([r for r in robot_ids for _ in ids], dtype=int)
        self.obstacle = np.array([o for _ in robot_ids for o in ids], dtype=int)
        self._items = list(zip(self.robot.tolist(), self.obstacle.tolist(), strict=True))
        self.model, self.data, self.distmax = model, mujoco.MjData(model), float(distmax)
        self._near = _Prefilter(model, self.data, self.robot, self.obstacle)
        self.names = [model.geom(g).name for g in range(model.ngeom)]
        self._fromto = np.zeros(6)
        self.closest: tuple[str, str] = ("", "")

    def __call__(self, sim: mujoco.MjData) -> float:
        """Clearance (m) of the state ``sim`` (negative: penetration depth)."""
        data, model = self.data, self.model
        data.qpos[:] = sim.qpos
        if model.nmocap:
            data.mocap_pos[:] = sim.mocap_pos
            data.mocap_quat[:] = sim.mocap_quat
        mujoco.mj_kinematics(model, data)
        near = self._near(data, self.distmax)
        best, closest = self.distmax, None
        geom_distance, distmax, fromto = mujoco.mj_geomDistance, self.distmax, self._fromto
        for r, o in compress(self._items, near):
            d = geom_distance(model, data, r, o, distmax, fromto)
            if d < best:
                best, closest = d, (r, o)
        self.closest = ("", "") if closest is None else tuple(self.names[g] for g in closest)
        return float(best)


# ---------------------------------------------------------------------- runs
def detect_stall(
    positions: np.ndarray, dt: float, window: float = 0.5, speed: float = 0.01
) -> bool:
    """Whether the last ``window`` seconds of ``positions`` (T, 3) moved slower than ``speed``.

    The end effector travelled less than ``speed · window`` metres (net
    displacement) over the window: the field has (nearly) come to rest. Away
    from the goal that is a stall in a local minimum.
    """
    positions = np.asarray(positions, dtype=float)
    count = int(round(window / dt))
    if count < 1 or len(positions) <= count:
        return False
    return bool(np.linalg.norm(positions[-1] - positions[-1 - count]) < speed * window)


@dataclass
class Run:
    """One closed-loop run, sampled every ``dt`` seconds, and its metrics.

    ``clearance[k]`` is the grader-side minimum signed distance between the
    robot and the obstacles at ``t[k]``; ``goal_error[k] = ‖x_ee(t_k) - x_goal‖``.
    """

    t: np.ndarray
    q: np.ndarray
    ee: np.ndarray
    clearance: np.ndarray
    goal: np.ndarray
    tolerance: float
    dt: float
    closest: list[tuple[str, str]] = field(default_factory=list)
    obstacle: np.ndarray | None = None  # (T, 3) moving-obstacle positions, when there is one

    @property
    def goal_error(self) -> np.ndarray:
        return np.linalg.norm(self.ee - self.goal, axis=1)

    @property
    def time_to_goal(self) -> float:
        """First time the end effector is within ``tolerance`` of the goal (``nan`` if never)."""
        inside = np.flatnonzero(self.goal_error <= self.tolerance)
        return float(self.t[inside[0]]) if len(inside) else math.nan

    @property
    def reached(self) -> bool:
        """The goal was reached, and the end effector is within tolerance at the end."""
        return bool(np.isfinite(self.time_to_goal) and self.goal_error[-1] <= self.tolerance)

    @property
    def min_clearance(self) -> float:
        return float(self.clearance.min())

    @property
    def min_clearance_time(self) -> float:
        return float(self.t[int(np.argmin(self.clearance))])

    @property
    def stalled(self) -> bool:
        """Came to rest away from the goal (a local minimum), see :func:`detect_stall`."""
        return (not self.reached) and detect_stall(self.ee, self.dt)

    def summary(self) -> dict:
        """The metrics as plain numbers (for tables and feedback)."""
        return {
            "reached": self.reached,
            "time_to_goal": self.time_to_goal,
            "final_error": float(self.goal_error[-1]),
            "min_clearance": self.min_clearance,
            "stalled": self.stalled,
        }


def simulate(
    arm: FrankaArm,
    controller: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    duration: float,
    goal,
    *,
    mode: str = "velocity",
    q0=None,
    obstacles: Sequence[str] | str | None = None,
    tolerance: float = 0.02,
    path: SinusoidPath | None = None,
    moving_obstacle: str = "moving_obstacle",
    record_every: int = 1,
    on_step: Callable[[float, np.ndarray], None] | None = None,
    acceleration_limits=None,
) -> Run:
    """Run ``controller`` in closed loop on the simulated ``arm`` for ``duration`` seconds.

    Every MuJoCo step (``arm.model.opt.timestep``, 1 ms) the controller is
    called as ``controller(t, q, q̇)`` and returns a (7,) command:

    * ``mode="velocity"`` (position-actuated arm): joint velocities ``q̇_cmd``,
      scaled down as a whole to the velocity limits and integrated into the servo reference,
      ``q_ref ← clip(q_ref + q̇_cmd Δt, lower, upper)``; the servos get
      ``q_ref + (k_v / k_p) q̇_cmd``, which cancels the lag their damping
      would cause. With ``acceleration_limits`` (rad/s², e.g.
      :data:`ACCELERATION_LIMITS`, the real Franka's) the change of ``q̇_cmd``
      from one step to the next is scaled down as a whole to ``a_max Δt``, as
      the robot's own rate limiter does: the arm cannot change its velocity at
      once (default: no limit, an ideal velocity source);
    * ``mode="torque"`` (torque-actuated arm): joint torques, clipped to the
      torque limits. Gravity compensation is the controller's job.

    The arm starts at rest at ``q0`` (default ``arm.home``). With ``path``,
    the mocap body ``moving_obstacle`` follows ``path.position(t)``. The
    clearance to ``obstacles`` (default: all but the floor) is measured by a
    :class:`ClearanceMonitor` every ``record_every`` steps. ``on_step(t,
    command)`` sees each converted command (e.g. to check it). ``arm.data``
    is advanced in place.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; valid modes: {', '.join(MODES)}")
    position_servos = arm.model.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE
    if position_servos != (mode == "velocity"):
        actuation = "position" if mode == "velocity" else "torque"
        raise ValueError(
            f"mode {mode!r} needs an arm loaded with actuation={actuation!r} "
            f"(labkit.load_arm(scene, actuation={actuation!r}))"
        )
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive seconds, got {duration!r}")
    goal = np.asarray(goal, dtype=float)
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"goal must be an end-effector position (3 numbers), got {goal!r}")
    if not (isinstance(record_every, int) and record_every >= 1):
        raise ValueError(f"record_every must be a positive integer, got {record_every!r}")
    if acceleration_limits is not None:
        if mode != "velocity":
            raise ValueError("acceleration_limits apply to velocity commands (mode='velocity')")
        acceleration_limits = np.broadcast_to(np.asarray(acceleration_limits, dtype=float), (7,))
        if not np.all(np.isfinite(acceleration_limits) & (acceleration_limits > 0)):
            raise ValueError(
                f"acceleration_limits must be positive rad/s², got {acceleration_limits!r}"
            )
    model, data = arm.model, arm.data
    mocap = -1
    if path is not None:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, moving_obstacle)
        mocap = int(model.body_mocapid[body]) if body >= 0 else -1
        if mocap < 0:
            raise ValueError(f"the scene has no moving (mocap) obstacle {moving_obstacle!r}")
        data.mocap_pos[mocap] = path.position(0.0)
    arm.set_q(arm.home if q0 is None else q0)
    data.time = 0.0
    monitor = ClearanceMonitor(arm, obstacles)
    dt = model.opt.timestep
    steps = int(round(duration / dt))
    qa, va = arm._qslice, arm.dof_adr
    lower, upper, vmax, tmax = arm.lower, arm.upper, arm.velocity_limits, arm.torque_limits
    reference = data.qpos[qa].copy()
    previous = np.zeros(7)  # the last velocity command (the arm starts at rest)
    max_change = None if acceleration_limits is None else acceleration_limits * model.opt.timestep
    # A position servo tau = kp (ctrl - q) - kv q̇ trails a moving reference by (kv / kp) q̇;
    # feeding that forward makes it track the commanded velocity without lag.
    lag = (
        -model.actuator_biasprm[:7, 2] / model.actuator_gainprm[:7, 0] if mode == "velocity" else 0
    )
    ee_site = arm.ee_site
    rows = steps // record_every + 1
    t_log, q_log, ee_log = np.zeros(rows), np.zeros((rows, 7)), np.zeros((rows, 3))
    clearance, closest = np.zeros(rows), []
    obstacle_log = np.zeros((rows, 3)) if mocap >= 0 else None

    def record(row: int) -> None:
        t_log[row] = data.time
        q_log[row] = data.qpos[qa]
        # site_xpos after mj_step belongs to the state before the step: recompute from qpos.
        clearance[row] = monitor(data)
        ee_log[row] = monitor.data.site_xpos[ee_site]
        closest.append(monitor.closest)
        if obstacle_log is not None:
            obstacle_log[row] = data.mocap_pos[mocap]

    record(0)
    for step in range(1, steps + 1):
        t = data.time
        if mocap >= 0:
            data.mocap_pos[mocap] = path.position(t)
        command = np.asarray(controller(t, data.qpos[qa].copy(), data.qvel[va].copy()), float)
        if command.shape != (7,):
            raise ValueError(f"the controller must return a (7,) command, got {command.shape}")
        if on_step is not None:
            on_step(t, command)
        if mode == "velocity":
            # Scale the whole vector (not joint by joint): clipping would turn its direction.
            qdot = command / max(1.0, float(np.max(np.abs(command) / vmax)))
            if max_change is not None:
                change = qdot - previous
                qdot = previous + change / max(1.0, float(np.max(np.abs(change) / max_change)))
                previous = qdot
            reference = np.clip(reference + qdot * dt, lower, upper)
            data.ctrl[:7] = reference + lag * qdot
        else:
            data.ctrl[:7] = np.clip(command, -tmax, tmax)
        mujoco.mj_step(model, data)
        if step % record_every == 0:
            record(step // record_every)
    return Run(
        t=t_log,
        q=q_log,
        ee=ee_log,
        clearance=clearance,
        goal=goal,
        tolerance=float(tolerance),
        dt=dt * record_every,
        closest=closest,
        obstacle=obstacle_log,
    )

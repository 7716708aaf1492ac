"""The Franka Panda arm: kinematics, collision and distance queries (limits, state and
dynamics: :class:`~labkit.robots.base.Robot`).

:class:`FrankaArm` wraps a compiled scene (``model``, ``data``). Queries such
as :meth:`FrankaArm.fk` or :meth:`FrankaArm.in_collision` run on a private
``MjData`` so that they never disturb the simulation state in ``data``; they
see the current finger opening and mocap (moving obstacle) poses of ``data``.

Conventions: ``q`` is the 7-vector of arm joint angles in radians; positions
are in metres in the world frame; a Jacobian maps ``q̇`` to the spatial
velocity ``[v; ω]`` of a point (linear rows first).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.robots import snapshots
from labkit.robots.base import Robot
from labkit.robots.scenes import ENV_CONTYPE, Obstacle, scene_spec

__all__ = [
    "DOF",
    "FrankaArm",
    "GeomDistance",
    "load_arm",
    "reload_arm",
    "JOINT_NAMES",
    "LINK_NAMES",
]

JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 8))
#: the arm's degrees of freedom, the length of a configuration q (the fingers are not counted)
DOF = len(JOINT_NAMES)
#: bodies that move with the arm joints, base to tip
LINK_NAMES = ("link1", "link2", "link3", "link4", "link5", "link6", "link7", "hand")
#: published joint velocity limits in rad/s
VELOCITY_LIMITS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


@dataclass(frozen=True)
class GeomDistance:
    """Signed distance between a robot geom and an environment geom.

    ``distance`` is negative when the geoms overlap (its magnitude is then the
    penetration depth). ``robot_point`` and ``obstacle_point`` are the witness
    points on each surface, so ``obstacle_point - robot_point`` points from the
    robot to the obstacle when ``distance > 0``.
    """

    robot_geom: str
    obstacle_geom: str
    robot_body: str
    distance: float
    robot_point: np.ndarray
    obstacle_point: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """Unit vector from the robot towards the obstacle (zero if the points coincide)."""
        delta = self.obstacle_point - self.robot_point
        norm = np.linalg.norm(delta)
        if norm < 1e-12:
            return np.zeros(3)
        return delta / norm if self.distance >= 0 else -delta / norm


def load_arm(
    scene: str = "empty",
    obstacles: Sequence[Obstacle] = (),
    actuation: str = "position",
) -> FrankaArm:
    """Load the Franka in ``scene`` with extra ``obstacles``.

    ``actuation`` is ``"position"`` (joint position servos, ``ctrl`` = target
    angles) or ``"torque"`` (``ctrl`` = joint torques). The arm starts at its
    ``home`` keyframe.
    """
    spec = scene_spec("franka", scene, obstacles=obstacles, actuation=actuation)
    # a compact pickle needs how it was loaded (labkit.robots.snapshots)
    return snapshots.remember(FrankaArm(spec.compile()), load_arm, scene, obstacles, actuation)


def reload_arm(arm: FrankaArm, actuation: str) -> FrankaArm:
    """A fresh arm in the same scene with the same extra obstacles as ``arm`` (which
    :func:`load_arm` made), with ``actuation`` (``"position"`` or ``"torque"``)."""
    recipe = getattr(arm, "_recipe", None)
    if recipe is None:
        raise ValueError("reload_arm needs an arm that labkit.load_arm(scene, obstacles) made")
    return load_arm(recipe.scene, recipe.obstacles, actuation)


class FrankaArm(Robot):
    """The Franka Panda in a compiled MuJoCo scene (joints, limits, state and dynamics come
    from :class:`~labkit.robots.base.Robot`)."""

    ndof = DOF
    joint_names = JOINT_NAMES
    link_names = LINK_NAMES
    loader = "labkit.load_arm"

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None):
        self._bind(model, data)
        start = int(self.qpos_adr[0])
        if not np.array_equal(self.qpos_adr, np.arange(start, start + 7)):
            raise ValueError("the Franka joints must be consecutive in qpos (as in models/franka)")
        # Slices are several times cheaper than index arrays in the hot query loops.
        self._qslice = slice(start, start + 7)
        self.velocity_limits = VELOCITY_LIMITS.copy()
        self.ee_site = model.site("ee").id
        # With zero geom margins MuJoCo reports a contact only where geoms touch or
        # penetrate, so any contact is a collision and reading contact.dist (about
        # 12 µs from Python, as long as the collision itself) can be skipped.
        self._contact_is_collision = not bool(np.any(model.geom_margin > 0))

        key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self.home = model.key_qpos[key, self.qpos_adr].copy()
        if data is None:
            mujoco.mj_resetDataKeyframe(model, self.data, key)
            mujoco.mj_forward(model, self.data)

        arm_bodies = {
            model.body(name).id for name in ("link0", *LINK_NAMES, "left_finger", "right_finger")
        }
        self.robot_geoms = np.array(
            [g for g in range(model.ngeom) if model.geom_bodyid[g] in arm_bodies]
        )
        self.obstacle_geoms = np.array(
            [
                g
                for g in range(model.ngeom)
                if model.geom_contype[g] & ENV_CONTYPE and model.geom_bodyid[g] not in arm_bodies
            ]
        )
        self._fromto = np.zeros(6)
        self._jac = np.zeros((6, model.nv))

    # ------------------------------------------------------------------ names
    def geom_names(self, geoms: np.ndarray) -> list[str]:
        return [self.model.geom(int(g)).name for g in geoms]

    def obstacle_names(self) -> list[str]:
        """Names of the environment geoms (floor, table, obstacles, ...)."""
        return self.geom_names(self.obstacle_geoms)

    def _geom_ids(self, names: Sequence[str] | None, pool: np.ndarray, what: str) -> np.ndarray:
        if names is None:
            return pool
        if isinstance(names, str):
            names = [names]
        valid = dict(zip(self.geom_names(pool), pool, strict=True))
        unknown = [n for n in names if n not in valid]
        if unknown:
            raise ValueError(f"unknown {what} {unknown}; valid names: {', '.join(valid)}")
        return np.array([valid[n] for n in names])

    # ------------------------------------------------------------ kinematics
    def _sync(self) -> mujoco.MjData:
        """The query data with the fingers and moving obstacles of the simulation state."""
        query = self._query
        query.qpos[:] = self.data.qpos
        if self.model.nmocap:
            query.mocap_pos[:] = self.data.mocap_pos
            query.mocap_quat[:] = self.data.mocap_quat
        return query

    def _set(self, q: np.ndarray) -> mujoco.MjData:
        query = self._sync()
        query.qpos[self._qslice] = q
        mujoco.mj_kinematics(self.model, query)
        return query

    def fk(self, q) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation matrix (3, 3) of the ``ee`` site (tool centre point)."""
        query = self._set(self.check_q(q))
        return query.site_xpos[self.ee_site].copy(), query.site_xmat[self.ee_site].reshape(
            3, 3
        ).copy()

    def body_pose(self, q, body: str) -> tuple[np.ndarray, np.ndarray]:
        """Position and rotation matrix of the frame of ``body`` (e.g. ``"link4"``, ``"hand"``)."""
        body_id = self._body_id(body)
        query = self._set(self.check_q(q))
        return query.xpos[body_id].copy(), query.xmat[body_id].reshape(3, 3).copy()

    def jacobian(self, q) -> np.ndarray:
        """The (6, 7) Jacobian of the ``ee`` site: rows are [linear velocity; angular velocity]."""
        query = self._set(self.check_q(q))
        mujoco.mj_comPos(self.model, query)
        mujoco.mj_jacSite(self.model, query, self._jac[:3], self._jac[3:], self.ee_site)
        return self._jac[:, self.dof_adr].copy()

    def point_jacobian(self, q, body: str, point) -> np.ndarray:
        """The (3, 7) Jacobian of a world-frame ``point`` rigidly attached to ``body``."""
        body_id = self._body_id(body)
        point = np.asarray(point, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"point must be 3 finite numbers, got {point!r}")
        query = self._set(self.check_q(q))
        mujoco.mj_comPos(self.model, query)
        mujoco.mj_jac(self.model, query, self._jac[:3], self._jac[3:], point, body_id)
        return self._jac[:3, self.dof_adr].copy()

    def _body_id(self, body: str) -> int:
        body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if body_id < 0:
            valid = [self.model.body(b).name for b in range(self.model.nbody)]
            raise ValueError(f"unknown body {body!r}; valid bodies: {', '.join(valid)}")
        return body_id

    # ------------------------------------------------------------- collision
    def _penetrating(self, query: mujoco.MjData) -> bool:
        """Whether the contacts of ``query`` (``mj_collision`` done) include a collision."""
        ncon = query.ncon
        if not ncon:
            return False
        # Only robot geoms have contype 1, so every contact involves the robot.
        return self._contact_is_collision or bool((query.contact.dist[:ncon] < 0).any())

    def _colliding(self) -> bool:
        """Whether the current query state has a touching or penetrating contact."""
        query = self._query
        mujoco.mj_collision(self.model, query)
        return self._penetrating(query)

    def in_collision(self, q) -> bool:
        """Whether the arm at ``q`` penetrates itself or the environment."""
        self._set(self.check_q(q))
        return self._colliding()

    def in_collision_batch(self, qs) -> np.ndarray:
        """Collision flags (N,) for configurations ``qs`` of shape (N, 7)."""
        qs = self.check_batch(qs)
        query, model = self._sync(), self.model
        qpos = query.qpos[self._qslice]
        kinematics, collision = mujoco.mj_kinematics, mujoco.mj_collision
        penetrating = self._penetrating
        flags = np.zeros(len(qs), dtype=bool)
        for i, q in enumerate(qs):
            qpos[:] = q
            kinematics(model, query)
            collision(model, query)
            if query.ncon:
                flags[i] = penetrating(query)
        return flags

    def first_collision(self, qs) -> int:
        """Index of the first configuration of ``qs`` (N, 7) in collision, or -1 if none.

        Configurations are checked in order and checking stops at the first
        collision: for a planner that wants to know how far along a segment it
        can go, cheaper than :meth:`in_collision_batch` of all of them.
        """
        return self._first_collision_unchecked(self.check_batch(qs))

    def _first_collision_unchecked(self, qs: np.ndarray) -> int:
        """:meth:`first_collision` of a float (N, 7) array (for callers that validated it)."""
        query, model = self._sync(), self.model
        qpos = query.qpos[self._qslice]
        kinematics, collision = mujoco.mj_kinematics, mujoco.mj_collision
        penetrating = self._penetrating
        for i, q in enumerate(qs):
            qpos[:] = q
            kinematics(model, query)
            collision(model, query)
            if query.ncon and penetrating(query):
                return i
        return -1

    def edge_free(self, q_a, q_b, resolution: float = 0.02) -> bool:
        """Whether the straight joint-space segment from ``q_a`` to ``q_b`` is collision-free.

        The segment is checked at both ends and at evenly spaced points no more
        than ``resolution`` radians apart in any joint (max-norm).
        """
        q_a, q_b = self.check_q(q_a, "q_a"), self.check_q(q_b, "q_b")
        if not resolution > 0:
            raise ValueError(f"resolution must be positive, got {resolution}")
        steps = max(1, int(np.ceil(np.max(np.abs(q_b - q_a)) / resolution)))
        ts = np.linspace(0.0, 1.0, steps + 1)[:, None]
        return not bool(np.any(self.in_collision_batch(q_a + ts * (q_b - q_a))))

    def contacts(self, q) -> list[tuple[str, str, float]]:
        """The penetrating contacts at ``q`` as (geom, geom, depth) — to explain a collision."""
        self._set(self.check_q(q))
        query = self._query
        mujoco.mj_collision(self.model, query)
        return [
            (self.model.geom(c.geom1).name, self.model.geom(c.geom2).name, float(c.dist))
            for c in query.contact[: query.ncon]
            if c.dist < 0
        ]

    # -------------------------------------------------------------- distance
    def distances(
        self,
        q,
        robot_geoms: Sequence[str] | None = None,
        obstacles: Sequence[str] | None = None,
        distmax: float = 1.0,
    ) -> list[GeomDistance]:
        """Signed distances between robot geoms and obstacle geoms at ``q``.

        Uses MuJoCo's ``mj_geomDistance``; pairs farther apart than ``distmax``
        are reported with ``distance = distmax`` and no meaningful witness
        points, so choose ``distmax`` above the influence distance you need.
        ``robot_geoms``/``obstacles`` select geoms by name (default: all).
        """
        robot_ids = self._geom_ids(robot_geoms, self.robot_geoms, "robot geoms")
        obstacle_ids = self._geom_ids(obstacles, self.obstacle_geoms, "obstacles")
        query = self._set(self.check_q(q))
        results = []
        for r in robot_ids:
            for o in obstacle_ids:
                distance = mujoco.mj_geomDistance(
                    self.model, query, int(r), int(o), distmax, self._fromto
                )
                results.append(
                    GeomDistance(
                        robot_geom=self.model.geom(int(r)).name,
                        obstacle_geom=self.model.geom(int(o)).name,
                        robot_body=self.model.body(int(self.model.geom_bodyid[r])).name,
                        distance=float(distance),
                        robot_point=self._fromto[:3].copy(),
                        obstacle_point=self._fromto[3:].copy(),
                    )
                )
        return results

    def min_distance(
        self, q, obstacles: Sequence[str] | None = None, distmax: float = 1.0
    ) -> GeomDistance:
        """The closest robot–obstacle pair at ``q`` (the floor excluded unless named)."""
        if obstacles is None:
            obstacles = [n for n in self.obstacle_names() if n != "floor"]
            if not obstacles:
                raise ValueError(
                    "the scene has no obstacles besides the floor; name the geoms to measure"
                )
        return min(
            self.distances(q, obstacles=obstacles, distmax=distmax), key=lambda d: d.distance
        )

    # ------------------------------------------------------------ simulation
    def set_q(self, q) -> None:
        """Place the simulated arm at ``q`` at rest (and aim position servos there)."""
        q = self.check_q(q)
        self.data.qpos[self.qpos_adr] = q
        self.data.qvel[self.dof_adr] = 0
        if self.model.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_AFFINE:
            self.data.ctrl[:7] = q
        mujoco.mj_forward(self.model, self.data)

    def set_obstacle_position(self, name: str, pos) -> None:
        """Move the mocap (moving) obstacle ``name`` to ``pos`` in the simulation state."""
        body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        mocap = self.model.body_mocapid[body_id] if body_id >= 0 else -1
        if mocap < 0:
            valid = [
                self.model.body(b).name
                for b in range(self.model.nbody)
                if self.model.body_mocapid[b] >= 0
            ]
            raise ValueError(
                f"{name!r} is not a moving obstacle; moving obstacles: {', '.join(valid) or 'none'}"
            )
        pos = np.asarray(pos, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"pos must be 3 finite numbers, got {pos!r}")
        self.data.mocap_pos[mocap] = pos

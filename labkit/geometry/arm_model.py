"""The Franka as spheres in its scene: batch collision checks and certified edges.

:class:`ArmSphereModel` puts the covering of :mod:`labkit.geometry.spheres` on the
forward kinematics of :mod:`labkit.geometry.chain` and checks it against the
environment geoms of the scene (boxes, spheres, capsules, the floor plane;
moving obstacles at their pose in ``arm.data`` when the model is built or
:meth:`~ArmSphereModel.sync` is called) and against itself, on exactly the geom
pairs MuJoCo checks (:mod:`labkit.geometry.contacts`).

**Conservative.** Every robot geom lies inside the union of its spheres, so
wherever MuJoCo reports a contact a sphere touches or overlaps the same
obstacle (or the same other link): the model never calls a configuration free
that MuJoCo calls colliding. It may call a free one colliding where only the
spheres' slack (≤ 2 mm by default) touches.

**Compiled.** The checks run in :mod:`labkit.geometry.compiled` (numba), one loop per
configuration. Environment distances go through a grid of lower bounds
(:mod:`labkit.geometry.obstacles`: at each node the distances to the nearest and the
second nearest obstacle, less ``(√3/2) h``, the farthest a point lies from its nearest node
at spacing ``h``, the distance being 1-Lipschitz): one look-up bounds a sphere's clearance
from below, and one exact sphere–obstacle distance makes it exact. The grid covers every
position a sphere can reach at any configuration (a bound along the chain). Self pairs go
from the geoms' bounding spheres to their axes to the sphere pairs; geom pairs that no
configuration can bring together are dropped (:mod:`labkit.geometry.self_pairs`: at any
configuration by a lower bound along the chain, within the joint limits by a Lipschitz
proof; a configuration beyond the limits checks them all).

Measured on these shared 2-core machines (one core, ``benchmarks/collision.py``,
table_clutter): about 660k configurations/s in batches of 256, 550k/s in batches of 16 and
190k/s one at a time (3.3×, 2.7× and 0.9× MuJoCo's own ``mj_kinematics`` +
``mj_collision`` loop in the same run). The same passes in numpy cost about 60 array
calls whatever the batch: 270k/s at 256, 6k/s one at a time.

**Certified edges.** :meth:`ArmSphereModel.edge_free` proves a whole straight
joint-space segment free under the sphere model (not only sampled points;
:mod:`labkit.geometry.edges`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from labkit.geometry import compiled
from labkit.geometry.chain import FIXED, HINGE, KinematicChain
from labkit.geometry.contacts import collides_with
from labkit.geometry.edges import CertifiedEdges, EdgeCheck
from labkit.geometry.obstacles import Obstacles, _Grid, configurations_near_obstacles
from labkit.geometry.self_pairs import SelfPairs
from labkit.geometry.sphere_arrays import SphereArrays
from labkit.geometry.spheres import DEFAULT_SLACK, Spheres
from labkit.robots.arm import DOF
from labkit.validation import as_configuration, as_configurations

__all__ = ["ArmSphereModel", "EdgeCheck", "Clearance", "Obstacles", "configurations_near_obstacles"]


@dataclass(frozen=True)
class Clearance:
    """Exact signed distances of the sphere model for N configurations.

    - ``obstacle`` (N, S): per sphere, the distance to the nearest obstacle it may
      collide with (``inf`` if none); ``nearest`` (N, S): that obstacle's index
      into :attr:`ArmSphereModel.obstacles` (-1 if none);
    - ``self_pairs`` (N, P): per self pair (:attr:`ArmSphereModel.pairs`), the
      distance between the two spheres.
    """

    obstacle: np.ndarray
    nearest: np.ndarray
    self_pairs: np.ndarray

    @property
    def minimum(self) -> np.ndarray:
        """(N,) the smallest distance of all spheres and pairs."""
        smallest = self.obstacle.min(axis=1, initial=np.inf)
        return np.minimum(smallest, self.self_pairs.min(axis=1, initial=np.inf))


class ArmSphereModel(SelfPairs, CertifiedEdges):
    """The sphere model of a :class:`~labkit.robots.arm.FrankaArm` in its scene.

    Build with :meth:`from_arm`. Attributes: ``chain``
    (:class:`~labkit.geometry.chain.KinematicChain`), ``spheres``
    (:class:`~labkit.geometry.spheres.Spheres`, S of them), ``obstacles``
    (:class:`Obstacles`, O), ``allowed`` (S, O) bool (the sphere–obstacle pairs
    MuJoCo checks), ``pairs`` (P, 2) (the sphere pairs standing for the self pairs
    MuJoCo checks, less the geom pairs no configuration at all brings together),
    ``pair_active`` (P,) bool (False for pairs proven apart within the joint limits,
    checked only beyond them), ``reach`` (S, 7) and ``pair_reach`` (P, 7) (see
    :meth:`motion_bound`). Pickles without its grid (rebuilt on loading).
    """

    def __init__(
        self,
        arm,
        chain: KinematicChain,
        spheres: Spheres,
        grid_step: float = 0.04,
    ):
        self.arm = arm
        self.chain = chain
        self.spheres = spheres
        self.grid_step = float(grid_step)
        if not (math.isfinite(self.grid_step) and self.grid_step > 0):
            raise ValueError(f"grid_step must be a positive number of metres, got {grid_step!r}")
        model = arm.model
        self._nbody = int(spheres.body.max()) + 1
        covered = spheres.covered()
        self._hosts = sorted(set(int(g) for g in spheres.geom))
        host_of = {int(g): k for k, g in enumerate(self._hosts)}
        self._sphere_group = np.array([host_of[int(g)] for g in spheres.geom])
        self._reference()
        self._groups()
        self._pairs(model, covered)
        self._data = mujoco.MjData(model)
        self._all_obstacles = [
            int(o)
            for o in arm.obstacle_geoms
            if any(collides_with(model, g, int(o)) for cov in set(covered) for g in cov)
        ]
        self._covered = covered
        self.sync()

    @classmethod
    def from_arm(cls, arm, slack: float = DEFAULT_SLACK, grid_step: float = 0.04) -> ArmSphereModel:
        """The model of ``arm`` (``labkit.load_arm(...)``): spheres reaching at most ``slack``
        beyond the capsules, an obstacle grid of spacing ``grid_step`` (m)."""
        chain = KinematicChain.from_arm(arm)
        return cls(arm, chain, Spheres.from_arm(arm, chain, slack), grid_step)

    # ----------------------------------------------------------------- setup
    def _reference(self) -> None:
        """Joint anchors and axes at q = 0, the sphere centres there, the reach matrix."""
        chain, spheres = self.chain, self.spheres
        positions, rotations = chain.frames(np.zeros((1, DOF)))
        positions, rotations = positions[0], rotations[0]
        self._anchor = positions + np.einsum("bij,bj->bi", rotations, chain.joint_pos)
        axes = np.einsum("bij,bj->bi", rotations, chain.joint_axis)
        norms = np.linalg.norm(axes, axis=1, keepdims=True)
        self._axis = np.divide(axes, norms, out=np.zeros_like(axes), where=norms > 0)
        self._world = positions[spheres.body] + np.einsum(
            "sij,sj->si", rotations[spheres.body], spheres.centre
        )
        self.reach = np.stack(
            [self._reach(spheres.body[s], self._world[s]) for s in range(len(spheres))]
        )

    def _groups(self) -> None:
        """Per robot geom (host), a *group*: its member spheres, a bounding sphere, and a
        segment with a radius that contains every member (a capsule's axis and its
        covering radius), for the coarse passes."""
        spheres = self.spheres
        self._members, centres, radii, segments, segment_radii = [], [], [], [], []
        for g in range(len(self._hosts)):
            members = np.flatnonzero(self._sphere_group == g)
            local, r = spheres.centre[members], spheres.radius[members]
            gaps = np.linalg.norm(local[:, None] - local[None], axis=-1)
            i, j = np.unravel_index(np.argmax(gaps), gaps.shape)
            start, end = local[i], local[j]
            axis = end - start
            t = np.clip((local - start) @ axis / max(float(axis @ axis), 1e-300), 0.0, 1.0)
            off_axis = np.linalg.norm(local - start - t[:, None] * axis, axis=1)
            centre = (start + end) / 2
            self._members.append(members)
            centres.append(centre)
            radii.append(np.max(np.linalg.norm(local - centre, axis=1) + r))
            segments.append((start, end))
            segment_radii.append(np.max(off_axis + r))
        self._group_body = np.array([spheres.body[m[0]] for m in self._members])
        self._group_centre = np.array(centres)
        self._group_radius = np.array(radii)
        self._segment_local = np.array(segments)  # (G, 2, 3)
        self._segment_radius = np.array(segment_radii)
        # Per body, the sphere centres in it, side by side as columns of one (3N, S) array,
        # so that each body is one matrix product into a slice of it (numpy passes).
        self._point_slices = []
        self._sphere_col = np.zeros(len(spheres), dtype=int)
        column = 0
        for b in range(self._nbody):
            s_idx = np.flatnonzero(spheres.body == b)
            if not len(s_idx):
                continue
            homogeneous = np.vstack([spheres.centre[s_idx].T, np.ones(len(s_idx))])  # (4, k)
            self._sphere_col[s_idx] = column + np.arange(len(s_idx))
            self._point_slices.append((b, homogeneous, slice(column, column + len(s_idx))))
            column += len(s_idx)
        self._npoints = column
        # grid extent: every sphere and group centre at every configuration
        world_groups = np.stack([self._group_world(g) for g in range(len(self._hosts))])
        root = self._anchor[self._hinges(self._nbody - 1)[0]]
        lows, highs = [], []
        for point, body in zip(
            np.concatenate([self._world, world_groups]),
            np.concatenate([spheres.body, self._group_body]),
            strict=True,
        ):
            if not self._hinges(int(body)):
                lows.append(point)
                highs.append(point)
                continue
            distance = self._distance_bound(int(body), point, root)
            lows.append(root - distance)
            highs.append(root + distance)
        self._extent = (np.min(lows, axis=0), np.max(highs, axis=0))

    def _group_world(self, g: int) -> np.ndarray:
        positions, rotations = self.chain.frames(np.zeros((1, DOF)))
        b = self._group_body[g]
        return positions[0, b] + rotations[0, b] @ self._group_centre[g]

    def _distance_bound(self, body: int, point: np.ndarray, root: np.ndarray) -> float:
        """A bound on the distance from the first joint's anchor to a point rigid in ``body``."""
        anchors = [self._anchor[k] for k in self._hinges(body)] + [point]
        return float(
            sum(np.linalg.norm(anchors[t + 1] - anchors[t]) for t in range(len(anchors) - 1))
        )

    def sync(self) -> None:
        """Read the obstacles' poses (moving obstacles included) from ``arm.data`` again and
        rebuild the distance grid (tens of milliseconds)."""
        model, data, source = self.arm.model, self._data, self.arm.data
        data.qpos[:] = source.qpos
        if model.nmocap:
            data.mocap_pos[:] = source.mocap_pos
            data.mocap_quat[:] = source.mocap_quat
        mujoco.mj_kinematics(model, data)
        self.obstacles = Obstacles.from_model(model, data, self._all_obstacles)
        self.allowed = np.array(
            [
                [any(collides_with(model, g, int(o)) for g in cov) for o in self.obstacles.geoms]
                for cov in self._covered
            ],
            dtype=bool,
        ).reshape(len(self.spheres), len(self.obstacles))
        # spheres that meet no obstacle are left out of the environment pass
        self._env_spheres = np.flatnonzero(self.allowed.any(axis=1))
        lower, upper = self._extent
        margin = 2 * self.grid_step
        self._grid = _Grid(self.obstacles, lower - margin, upper + margin, self.grid_step)
        # infinite where a sphere may not meet the obstacle: it can never be the reason
        self._allowed_inf = np.where(self.allowed, 0.0, np.inf)
        self._compiled = self._compiled_arrays()

    def _compiled_arrays(self) -> SphereArrays:
        """The arrays of :mod:`labkit.geometry.compiled` for this model (after :meth:`sync`)."""
        chain, nb, grid = self.chain, self._nbody, self._grid
        offsets = chain._offsets[:nb, :3, :].copy()
        post = np.tile(np.eye(4)[:3], (nb, 1, 1))
        joint = np.full(nb, -1)
        for b in range(nb):
            if chain.parent[b] < 0:
                world = np.vstack([chain._world, [0.0, 0.0, 0.0, 1.0]])
                offsets[b] = (world @ chain._offsets[b])[:3]
            if chain.joint_kind[b] == HINGE:
                joint[b] = chain.joint_index[b]
                if chain._post[b] is not None:
                    post[b] = chain._post[b][:3]
            elif chain.joint_kind[b] != FIXED:
                raise ValueError(f"body {chain.names[b]!r} carries spheres and slides")
        return SphereArrays.make(
            offsets=offsets,
            post=post,
            has_post=[p is not None for p in chain._post[:nb]],
            parent=chain.parent[:nb],
            joint=joint,
            ref=chain._ref,
            lower=self.arm.lower,
            upper=self.arm.upper,
            sphere_body=self.spheres.body,
            sphere_centre=self.spheres.centre,
            sphere_radius=self.spheres.radius,
            env_spheres=self._env_spheres,
            grid_scale=grid.scale,
            grid_shift=grid.shift,
            grid_shape=grid.shape,
            grid_strides=grid.strides,
            grid_first=grid.first,
            grid_second=grid.second,
            grid_nearest=grid.nearest,
            obs_pos=self.obstacles.pos,
            obs_rot_t=self.obstacles.rot.transpose(0, 2, 1),
            obs_half=self.obstacles.half,
            obs_round=self.obstacles.rounding,
            allowed_inf=self._allowed_inf,
            group_centre=self._group_centre,
            group_body=self._group_body,
            group_segment=self._segment_local,
            group_segment_radius=self._segment_radius,
            gp_groups=self._group_pairs,
            gp_threshold=self._group_radius[self._group_pairs].sum(axis=1),
            gp_start=self._pair_start,
            gp_count=self._pair_count,
            gp_apart=self._apart,
            pairs=self.pairs,
            pair_radius=self._pair_radius,
            reach=self.reach,
            gp_reach=np.array(
                [
                    self.pair_reach[start : start + count].max(axis=0, initial=0.0)
                    for start, count in zip(self._pair_start, self._pair_count, strict=True)
                ]
            ).reshape(-1, DOF),
        )

    def __getstate__(self) -> dict:
        # the grid (a few MB), the scratch MjData and the compiled arrays are rebuilt on
        # unpickling
        state = self.__dict__.copy()
        del state["_grid"], state["_data"], state["_compiled"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._data = mujoco.MjData(self.arm.model)
        self.sync()

    # ------------------------------------------------------------ validation
    def _check(self, qs, name: str = "qs") -> np.ndarray:
        return np.ascontiguousarray(as_configurations(qs, DOF, name), dtype=float)

    # ---------------------------------------------------------------- passes
    def _points(self, qs: np.ndarray) -> np.ndarray:
        """World positions (3, N, S), coordinate-major, of every sphere centre (column
        ``_sphere_col[s]`` for sphere ``s``), in numpy (set-up and dense clearances)."""
        n = len(qs)
        transforms = self.chain.transforms(qs, bodies=self._nbody)
        rows = transforms.reshape(self.chain.nbody, 3 * n, 4)
        out = np.empty((3 * n, self._npoints))
        for b, homogeneous, columns in self._point_slices:
            np.matmul(rows[b], homogeneous, out=out[:, columns])
        return out.reshape(3, n, self._npoints)

    def in_collision_batch(self, qs) -> np.ndarray:
        """Flags (N,) for configurations ``qs`` (N, 7): some sphere touches an obstacle it
        may collide with, or the two spheres of a self pair touch. Never False where MuJoCo
        finds a contact (the spheres cover the geoms)."""
        qs = self._check(qs)
        return compiled.in_collision_batch(qs, self._compiled, np.zeros(len(qs), dtype=bool))

    def first_collision(self, qs) -> int:
        """Index of the first configuration of ``qs`` (N, 7) in collision, or -1 if none
        (as :meth:`FrankaArm.first_collision`: in order, stopping at the first)."""
        return int(compiled.first_collision(self._check(qs), self._compiled))

    def in_collision(self, q) -> bool:
        """Whether configuration ``q`` (7,) is in collision under the sphere model."""
        q = np.ascontiguousarray(as_configuration(q, DOF), dtype=float)
        return compiled.first_collision(q[None], self._compiled) == 0

    # ------------------------------------------------------------ clearance
    def sphere_centres(self, qs) -> np.ndarray:
        """World positions (N, S, 3) of the sphere centres at configurations ``qs`` (N, 7)."""
        points = self._points(self._check(qs))
        return points[:, :, self._sphere_col].transpose(1, 2, 0)

    def clearance(self, qs) -> Clearance:
        """Exact signed distances of every sphere to the obstacles and of every self pair,
        for configurations ``qs`` (N, 7) (all pairs, dense: for analysis and tests)."""
        points = self.sphere_centres(qs)  # (N, S, 3)
        distances = self.obstacles.distances(points) + self._allowed_inf  # (N, S, O)
        distances -= self.spheres.radius[:, None]
        if distances.shape[2]:
            nearest = distances.argmin(axis=2)
            obstacle = np.take_along_axis(distances, nearest[..., None], 2)[..., 0]
            nearest = np.where(np.isfinite(obstacle), nearest, -1)
        else:
            obstacle = np.full(points.shape[:2], np.inf)
            nearest = np.full(points.shape[:2], -1)
        delta = points[:, self.pairs[:, 0]] - points[:, self.pairs[:, 1]]
        gaps = np.linalg.norm(delta, axis=-1) - self.spheres.radius[self.pairs].sum(axis=1)
        return Clearance(obstacle=obstacle, nearest=nearest, self_pairs=gaps)

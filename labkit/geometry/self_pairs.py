"""The self pairs of the sphere model: which sphere pairs stand for the geom pairs MuJoCo
checks, and which of them no configuration can bring together.

Self pairs go, in a pass (:mod:`labkit.geometry.compiled`), from the geoms' bounding
spheres to their axes (a segment distance, the capsule grown by the covering radius contains
the spheres) to the sphere pairs. Geom pairs that no configuration can bring together are dropped at set-up: by a
lower bound along the chain (:meth:`SelfPairs._static_gap`) at any configuration, and by a
Lipschitz proof over the joint limits for pairs that depend on at most two joints
(:meth:`SelfPairs._apart_within_limits`; a batch with a row beyond the limits checks them
all).

:class:`SelfPairs` is a part of :class:`~labkit.geometry.arm_model.ArmSphereModel`
(a mixin): it reads the model's chain, spheres, groups and point columns
(``_hinges``, ``_reach``, ``_anchor``, ``_world``, ``_members``, ``_group_*``,
``_sphere_col``, ``_points``) and sets ``pairs``, ``pair_reach``, ``pair_active`` and the
arrays of the self passes.
"""

from __future__ import annotations

import numpy as np

from labkit.geometry.contacts import collides_with
from labkit.robots.arm import DOF

__all__ = ["SelfPairs"]

#: geom pairs proven apart within the joint limits, per robot (see _apart_within_limits)
_APART: dict[bytes, np.ndarray] = {}


class SelfPairs:
    """The self-pair set-up of :class:`~labkit.geometry.arm_model.ArmSphereModel` (a mixin;
    module docstring)."""

    def _static_gap(self, body_a: int, point_a, body_b: int, point_b) -> float:
        """A lower bound, over all configurations, on the distance between two points rigid
        in chain bodies ``body_a`` and ``body_b`` (at ``point_a``, ``point_b`` when q = 0).

        The points are joined by rigid segments through the joint anchors below their
        common ancestor (each segment lies in one body, so its length ``ℓ_t`` never
        changes), and ``|x_a − x_b| ≥ 2 max ℓ − Σ ℓ`` (reverse triangle inequality).
        """
        hinges_a, hinges_b = self._hinges(body_a), self._hinges(body_b)
        common = 0
        while common < min(len(hinges_a), len(hinges_b)) and hinges_a[common] == hinges_b[common]:
            common += 1
        path = (
            [point_a]
            + [self._anchor[k] for k in reversed(hinges_a[common:])]
            + [self._anchor[k] for k in hinges_b[common:]]
            + [point_b]
        )
        lengths = [np.linalg.norm(path[t + 1] - path[t]) for t in range(len(path) - 1)]
        return 2 * max(lengths) - sum(lengths)

    def _pairs(self, model, covered) -> None:
        """The self pairs MuJoCo checks, as sphere pairs grouped by geom pair."""
        spheres = self.spheres
        ng = len(self._hosts)
        world_groups = np.stack([self._group_world(g) for g in range(ng)])
        group_pairs, sphere_pairs, bounds = [], [], []
        self._pruned = []
        for ga in range(ng):
            for gb in range(ga + 1, ng):
                a, b = self._members[ga][0], self._members[gb][0]
                if not any(collides_with(model, x, y) for x in covered[a] for y in covered[b]):
                    continue
                body_a, body_b = int(self._group_body[ga]), int(self._group_body[gb])
                gap = self._static_gap(body_a, world_groups[ga], body_b, world_groups[gb])
                if gap > self._group_radius[ga] + self._group_radius[gb]:
                    self._pruned.append((self._hosts[ga], self._hosts[gb]))
                    continue
                members = [(i, j) for i in self._members[ga] for j in self._members[gb]]
                group_pairs.append((ga, gb))
                sphere_pairs.append(members)
                bounds.append(self._pair_reach(body_a, body_b, members))
        self._group_pairs = np.array(group_pairs, dtype=int).reshape(-1, 2)
        offsets = np.cumsum([0] + [len(m) for m in sphere_pairs])
        self.pairs = np.array([p for members in sphere_pairs for p in members], dtype=int).reshape(
            -1, 2
        )
        self.pair_reach = np.concatenate(bounds) if bounds else np.zeros((0, DOF))
        self._pair_start = offsets[:-1].astype(int)
        self._pair_count = np.diff(offsets).astype(int)
        self._pair_cols = self._sphere_col[self.pairs]
        self._pair_radius = spheres.radius[self.pairs].sum(axis=1)
        # geom pairs that no configuration within the joint limits brings together
        key = b"".join(
            np.ascontiguousarray(a).tobytes()
            for a in (
                spheres.centre,
                spheres.radius,
                spheres.body,
                self.chain.offset_pos,
                self.chain.offset_quat,
                self.arm.lower,
                self.arm.upper,
                self._group_pairs,
            )
        )
        if key not in _APART:  # the same robot in another scene: proven once (0.2 s)
            _APART[key] = np.array(
                [self._apart_within_limits(k) for k in range(len(group_pairs))], dtype=bool
            ).reshape(len(group_pairs))
        self._apart = _APART[key]
        self.pair_active = ~np.repeat(self._apart, self._pair_count)

    def _apart_within_limits(self, k: int) -> bool:
        """Whether geom pair ``k`` is proven apart at every configuration within the joint
        limits (only for pairs whose distance depends on at most two joints).

        The pair's distance ``D`` (the least over its sphere pairs) changes by at most
        ``Σ_j L_j |Δq_j|`` (``L`` the largest :attr:`pair_reach` of its members), so on a
        box of joint values with centre ``c`` and half-widths ``w``,
        ``D ≥ D(c) − Σ_j L_j w_j``. Boxes over the limits are halved until that bound is
        positive on all of them (apart), or ``D(c) ≤ 0`` somewhere (they can touch), or the
        boxes get too small or too many (not proven: the pair stays checked).
        """
        members = np.arange(self._pair_start[k], self._pair_start[k] + self._pair_count[k])
        lipschitz = self.pair_reach[members].max(axis=0)
        joints = np.flatnonzero(lipschitz > 1e-12)
        if len(joints) == 0 or len(joints) > 2:
            return False
        lower, upper = self.arm.lower[joints], self.arm.upper[joints]
        reference = (self.arm.lower + self.arm.upper) / 2
        cols = self._pair_cols[members]
        radius = self._pair_radius[members]
        counts = np.full(len(joints), 16)
        half = (upper - lower) / counts / 2
        axes = [lower[d] + half[d] * (2 * np.arange(counts[d]) + 1) for d in range(len(joints))]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(joints))
        while True:
            qs = np.repeat(reference[None], len(centres), axis=0)
            qs[:, joints] = centres
            points = self._points(qs)
            delta = np.take(points, cols[:, 0], axis=2) - np.take(points, cols[:, 1], axis=2)
            distance = (np.sqrt(np.square(delta).sum(axis=0)) - radius).min(axis=1)
            if (distance <= 0).any():
                return False
            unsure = distance - lipschitz[joints] @ half <= 1e-6
            if not unsure.any():
                return True
            half = half / 2
            if half.max() < 1e-4 or unsure.sum() * 2 ** len(joints) > 200_000:
                return False
            signs = np.array(np.meshgrid(*[[-1, 1]] * len(joints), indexing="ij"))
            signs = signs.reshape(len(joints), -1).T
            centres = (centres[unsure][:, None] + signs * half).reshape(-1, len(joints))

    def _pair_reach(self, body_a: int, body_b: int, members) -> np.ndarray:
        """(pairs, 7): per sphere pair, the reach of both spheres about the joints below the
        bodies' common ancestor (the joints that change their distance)."""
        hinges_a, hinges_b = self._hinges(body_a), self._hinges(body_b)
        common = [k for k in hinges_a if k in hinges_b]
        top = common[-1] if common else -1
        out = []
        for i, j in members:
            out.append(
                self._reach(body_a, self._world[i], below=top)
                + self._reach(body_b, self._world[j], below=top)
            )
        return np.array(out)

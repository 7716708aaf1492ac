"""Motion bounds and certified edges of the sphere model.

:meth:`CertifiedEdges.edge_free` proves a whole straight joint-space segment free under
the sphere model (not only sampled points): clearances are signed distances, 1-Lipschitz
in the sphere centres, and :meth:`CertifiedEdges.motion_bound` bounds how far each centre
travels, so two samples whose clearances add up to more than the motion between them
certify the interval.

:class:`CertifiedEdges` is a part of :class:`~labkit.geometry.arm_model.ArmSphereModel`
(a mixin): it holds the bounds along the chain that every motion bound rests on
(``_hinges``, ``_reach``: the reach matrix ``R`` of :meth:`CertifiedEdges.motion_bound`,
used by the model's set-up and self pairs too), and reads the model's ``reach``,
``pair_reach`` and its compiled arrays (:mod:`labkit.geometry.compiled`, which runs the
certificate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from labkit.geometry import compiled
from labkit.geometry.chain import HINGE
from labkit.robots.arm import DOF
from labkit.validation import as_configuration

__all__ = ["CertifiedEdges", "EdgeCheck"]

#: the most pieces a failing edge interval is split into per pass
_MAX_PIECES = 64


@dataclass(frozen=True)
class EdgeCheck:
    """The answer of :meth:`~labkit.geometry.arm_model.ArmSphereModel.edge_free`: ``free`` (the whole segment is
    certified collision-free) and ``checked`` (configurations evaluated). Unpacks as
    ``free, checked = model.edge_free(q_a, q_b)``."""

    free: bool
    checked: int

    def __iter__(self):
        yield self.free
        yield self.checked


class CertifiedEdges:
    """Motion bounds and certified edges of
    :class:`~labkit.geometry.arm_model.ArmSphereModel` (a mixin; module docstring)."""

    def _hinges(self, body: int) -> list[int]:
        """Chain bodies with a hinge from the root down to ``body`` (included)."""
        path = []
        while body >= 0:
            if self.chain.joint_kind[body] == HINGE:
                path.append(int(body))
            body = int(self.chain.parent[body])
        return path[::-1]

    def _reach(self, body: int, point: np.ndarray, below: int = -1) -> np.ndarray:
        """(7,) bounds on the distance from each joint's axis to a point rigid in ``body``
        (at ``point`` when q = 0), over all configurations; 0 for joints that do not
        move it or are at or above chain body ``below``."""
        hinges = self._hinges(body)
        if below >= 0:
            above = set(self._hinges(below))
            hinges = [k for k in hinges if k not in above]
        out = np.zeros(DOF)
        anchors = [self._anchor[k] for k in hinges] + [point]
        # lengths of the rigid segments anchor_k -> anchor_k+1 -> ... -> point
        lengths = [np.linalg.norm(anchors[t + 1] - anchors[t]) for t in range(len(hinges))]
        for t, k in enumerate(hinges):
            first = anchors[t + 1] - anchors[t]
            perp = first - (first @ self._axis[k]) * self._axis[k]
            out[self.chain.joint_index[k]] = np.linalg.norm(perp) + sum(lengths[t + 1 :])
        return out

    # ------------------------------------------------------------ motion
    def motion_bound(self, dq) -> np.ndarray:
        """Upper bounds (S,) on how far each sphere centre travels along the straight
        joint-space move ``q → q + dq`` (from any ``q``).

        The centre ``x_i`` moves with ``ẋ_i = Σ_j q̇_j a_j × (x_i − p_j)`` (``a_j`` the unit
        axis of joint ``j``, ``p_j`` a point on it), so its speed is at most
        ``Σ_j |q̇_j| ρ_ij`` with ``ρ_ij`` the distance from axis ``j`` to ``x_i``, and the
        path length over the move at most ``Σ_j R_ij |dq_j|`` (:attr:`reach` = ``R``) for
        any ``R_ij ≥ ρ_ij``. ``R`` holds for every configuration: from the anchor of joint
        ``j`` the centre is reached through the anchors of the joints after it, each
        segment rigid in one body (constant length ``ℓ``); the first segment turns about
        axis ``j`` itself, so only its part perpendicular to the axis counts:
        ``R_ij = |perp_j(ℓ₁)| + Σ_{t>1} ℓ_t`` (triangle inequality). Joints that do not
        move the sphere have ``R_ij = 0``.
        """
        dq = as_configuration(dq, DOF, "dq")
        return self.reach @ np.abs(dq)

    def pair_motion_bound(self, dq) -> np.ndarray:
        """Upper bounds (P,) on how much each self pair's centre distance can change along
        ``dq``: the two spheres' path lengths relative to the bodies' common ancestor (only
        the joints between them count; their distance ignores the rest)."""
        dq = as_configuration(dq, DOF, "dq")
        return self.pair_reach @ np.abs(dq)

    # ------------------------------------------------------------ edges
    def edge_free(self, q_a, q_b, resolution: float = 0.05, min_step: float = 1e-4) -> EdgeCheck:
        """Whether the whole straight segment ``q_a → q_b`` is collision-free under the
        sphere model, certified (not only at samples).

        The segment is sampled at points no more than ``resolution`` radians apart
        (max-norm), ends first and then halving the spacing, stopping at a collision. Between
        samples ``k`` and ``k+1`` every sphere centre travels at most ``b_i``
        (:meth:`motion_bound` of the interval), and its clearance ``c_i`` — a signed
        distance, 1-Lipschitz in the centre — changes by at most the distance travelled:
        at a point ``t`` of the interval, ``c_i(t) ≥ c_i(k) − ℓ`` and
        ``c_i(t) ≥ c_i(k+1) − (b_i − ℓ)`` with ``ℓ`` the path length up to ``t``; the
        larger of the two is smallest when they are equal, at ``(c_i(k) + c_i(k+1) − b_i)
        / 2``. So ``c_i(k) + c_i(k+1) > b_i`` for every sphere (and, for a self pair, the
        two spheres' bounds added) certifies the interval. Intervals that fail are split
        into ``m`` pieces with ``m`` from the worst ratio of bound to
        clearance (a bisection that skips the levels it would fail anyway), until every
        piece is certified, a sample collides (not free), or a piece would be shorter
        than ``min_step`` radians (not free: the spheres graze something, closer than
        the bound can separate).
        """
        q_a = as_configuration(q_a, DOF, "q_a")
        q_b = as_configuration(q_b, DOF, "q_b")
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be a positive number of radians, got {resolution!r}")
        if not (math.isfinite(min_step) and min_step > 0):
            raise ValueError(f"min_step must be a positive number of radians, got {min_step!r}")
        return EdgeCheck(*self._edge_free_unchecked(q_a, q_b, float(resolution), float(min_step)))

    def _edge_free_unchecked(
        self, q_a: np.ndarray, q_b: np.ndarray, resolution: float, min_step: float
    ) -> tuple[bool, int]:
        """:meth:`edge_free` for float vectors and arguments already checked."""
        free, checked = compiled.edge_free(q_a, q_b, self._compiled, resolution, min_step)
        return bool(free), int(checked)

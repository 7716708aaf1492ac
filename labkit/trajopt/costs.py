"""The costs of CHOMP and STOMP on the Franka: the obstacle cost of the sphere model and the
smoothness of the knots, and the objective the grader recomputes.

The obstacle cost (Zucker et al. 2013, eq. 9)
---------------------------------------------
Each row ``i`` of the sphere model's clearance vector (:class:`~labkit.geometry.symbolic.
SymbolicArm`: a sphere and an obstacle MuJoCo checks, optionally the self pairs) has a
signed distance ``d_i(q)`` (m, negative inside). CHOMP's potential of a distance is

    c(d) = 0                       for d > ε,
           (ε − d)² / (2ε)         for 0 ≤ d ≤ ε,
           ε/2 − d                 for d < 0,

zero beyond the margin ``ε``, quadratic inside it and linear in the penetration, with a
continuous slope ``c'(d) = −(ε − d)/ε`` that reaches −1 at contact and stays there (a
Huber function of ``ε − d``, divided by ``ε``). The cost of a configuration is
``C(q) = Σ_i c(d_i(q))`` and its gradient ``∇C(q) = Σ_i c'(d_i) ∇d_i(q)``, the rows'
outward normals pulled back through the sphere centres' Jacobians; CasADi writes both
from the same SX expressions as the clearance (reverse mode: one gradient costs about
three evaluations, against seven columns for the full clearance Jacobian).

Between the knots the arm moves on straight joint-space segments (:mod:`labkit.trajopt.
problem`), and a cost that looks only at the knots lets a link cut an obstacle's corner
between two of them (the grader checks 10 points per interval). With ``resolution`` ``r``
the cost is taken at ``r`` points per interval, ``q(s) = (1 − s) q_k + s q_{k+1}``,
``s = j / r``, ``j = 0 … r−1``, and at the last knot, each weighted ``1/r`` so the total
does not grow with ``r``:

    F_obs(Q) = (1/r) Σ_k Σ_j C((1 − s_j) q_k + s_j q_{k+1}) + (1/r) C(q_N).

A point at ``s`` passes ``(1 − s)`` of its gradient to ``q_k`` and ``s`` to ``q_{k+1}``,
and the same split of its cost gives the per-knot costs STOMP needs (they sum to
``F_obs``). The original CHOMP also weights each point by its workspace speed and removes
the velocity-parallel part of the gradient (arc-length parametrisation); on a fixed
time grid with a smoothness term that keeps the speed even, the plain sum is what the
lab uses, and the one the grader recomputes.

Smoothness (written with ``np.diff`` on the knots, not with a matrix)
--------------------------------------------------------------------
``order=1`` is CHOMP's sum of squared velocity differences, ``½ Σ_{k=0}^{N−1}
‖q_{k+1} − q_k‖²`` (rad²); ``order=2`` is STOMP's sum of squared accelerations on the
knots padded with the arm at rest (``q_{−1} = q_0``, ``q_{N+1} = q_N``, the model of
:mod:`~labkit.trajopt.problem`), ``½ Σ_{k=0}^{N} ‖q_{k+1} − 2 q_k + q_{k−1}‖²``. Neither
divides by ``dt``: the weights of :class:`TrajectoryObjective` then mean the same for
every duration.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from labkit.geometry.symbolic import SymbolicArm
from labkit.trajopt.problem import TrajectoryProblem
from labkit.validation import positive, whole

__all__ = [
    "ObstacleCost",
    "ObstacleTerms",
    "TrajectoryObjective",
    "obstacle_potential",
    "smoothness",
]


def obstacle_potential(distances, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """CHOMP's ``c(d)`` and its derivative ``c'(d)`` for signed distances ``distances`` (any
    shape, m) and margin ``epsilon`` (m): see the module docstring."""
    epsilon = positive(epsilon, "epsilon", "the margin in metres")
    d = np.asarray(distances, dtype=float)
    inside = np.maximum(epsilon - d, 0.0)  # how far inside the margin
    quadratic = inside <= epsilon
    value = np.where(quadratic, inside**2 / (2 * epsilon), inside - epsilon / 2)
    slope = -np.where(quadratic, inside / epsilon, 1.0)
    return value, slope


def smoothness(positions, order: int = 1) -> float:
    """The smoothness cost of knots ``positions`` (N+1, dof), rad² (module docstring):
    ``order=1`` ``½ Σ ‖q_{k+1} − q_k‖²``, ``order=2`` ``½ Σ ‖q_{k+1} − 2q_k + q_{k−1}‖²``
    on the knots padded with the arm at rest."""
    q = np.asarray(positions, dtype=float)
    if q.ndim != 2 or len(q) < 2:
        raise ValueError(f"positions must have shape (N+1, dof) with N >= 1, got {q.shape}")
    if order == 1:
        return 0.5 * float(np.sum(np.diff(q, axis=0) ** 2))
    if order == 2:
        padded = np.concatenate([q[:1], q, q[-1:]])
        return 0.5 * float(np.sum(np.diff(padded, n=2, axis=0) ** 2))
    raise ValueError(f"order must be 1 (velocities) or 2 (accelerations), got {order!r}")


@dataclass(frozen=True, eq=False)
class ObstacleTerms:
    """The obstacle cost of one trajectory (:meth:`ObstacleCost.evaluate`).

    - ``total``: ``F_obs(Q)``;
    - ``per_knot`` (N+1,): each sample's cost split between its interval's two knots
      (``(1 − s)`` and ``s``), so ``per_knot.sum() == total``;
    - ``gradient`` (N+1, 7): ``∂F_obs / ∂q_k`` (None when not asked for);
    - ``least`` (N+1,): the smallest signed distance over the rows at the knot and at the
      samples of the interval after it, m (negative: a penetration of the sphere model).
    """

    total: float
    per_knot: np.ndarray
    gradient: np.ndarray | None
    least: np.ndarray


class ObstacleCost:
    """CHOMP's obstacle cost ``F_obs`` of knots (N+1, 7) for a :class:`TrajectoryProblem`.

    ``epsilon`` is the margin (m) beyond which an obstacle costs nothing; ``resolution``
    the points per interval where the cost is taken (1: the knots alone); ``self_pairs``
    adds the sphere pairs of the arm with itself to the rows; ``symbolic`` reuses a
    :class:`~labkit.geometry.symbolic.SymbolicArm` of ``problem.arm`` (building one takes
    0.2–2 s). Calls: :meth:`evaluate` (everything in one pass), :meth:`evaluate_many`
    (a batch of trajectories), :meth:`value`,
    :meth:`gradient`, :meth:`per_knot`, :meth:`configuration_cost` (``C(q)`` of a batch).
    """

    #: a value once built (its mapped functions are a cache): a student worker gets it once
    #: (pickled with the mapped functions a test's calls made, 16 MB; then by token)
    _send_once = True

    def __init__(
        self,
        problem: TrajectoryProblem,
        epsilon: float = 0.05,
        resolution: int = 2,
        self_pairs: bool = False,
        symbolic: SymbolicArm | None = None,
    ):
        if not isinstance(problem, TrajectoryProblem):
            raise ValueError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
        self.problem = problem
        self.epsilon = positive(epsilon, "epsilon", "the margin in metres")
        self.resolution = whole(resolution, "resolution (points per interval)")
        if symbolic is None:
            symbolic = SymbolicArm.from_arm(problem.arm, self_pairs=self_pairs)
        elif not isinstance(symbolic, SymbolicArm) or symbolic.model.arm is not problem.arm:
            raise ValueError("symbolic must be a SymbolicArm built from problem.arm")
        elif symbolic.self_pairs != bool(self_pairs):
            raise ValueError(
                f"symbolic was built with self_pairs={symbolic.self_pairs}, not {self_pairs}"
            )
        self.symbolic = symbolic
        q = ca.SX.sym("q", 7)
        d = symbolic.clearance(q)
        inside = ca.fmax(self.epsilon - d, 0)
        c = ca.if_else(
            inside <= self.epsilon, inside**2 / (2 * self.epsilon), inside - self.epsilon / 2
        )
        cost = ca.sum1(c)
        least = ca.mmin(d) if d.shape[0] else ca.SX(np.inf)
        self._value = ca.Function("obstacle_cost", [q], [cost, least])
        self._both = ca.Function("obstacle_cost_gradient", [q], [cost, least, ca.gradient(cost, q)])
        self._maps: dict[tuple[str, int], ca.Function] = {}
        r = self.resolution
        self._s = np.arange(r) / r  # (r,) positions of the samples in each interval

    def _mapped(self, gradient: bool, count: int) -> ca.Function:
        key = ("both" if gradient else "value", count)
        if key not in self._maps:
            self._maps[key] = (self._both if gradient else self._value).map(count)
        return self._maps[key]

    def _samples(self, knots: np.ndarray) -> np.ndarray:
        """(N·r + 1, 7): r points per interval, then the last knot."""
        s = self._s[None, :, None]
        inner = (1 - s) * knots[:-1, None] + s * knots[1:, None]  # (N, r, 7)
        return np.concatenate([inner.reshape(-1, 7), knots[-1:]])

    def configuration_cost(self, qs) -> np.ndarray:
        """``C(q) = Σ_i c(d_i(q))`` (M,) for configurations ``qs`` (M, 7)."""
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        if qs.ndim != 2 or qs.shape[1] != 7 or not len(qs):
            raise ValueError(f"qs must have shape (M, 7) with M >= 1, got {qs.shape}")
        cost, _ = self._mapped(False, len(qs))(qs.T)
        return np.asarray(cost).ravel()

    def evaluate(self, positions, gradient: bool = True) -> ObstacleTerms:
        """:class:`ObstacleTerms` of knots ``positions`` (N+1, 7) (the gradient if asked)."""
        knots = self.problem.check_positions(positions)
        return self._evaluate(knots[None], gradient)[0]

    def evaluate_many(self, trajectories, gradient: bool = False) -> list[ObstacleTerms]:
        """:class:`ObstacleTerms` of each of ``trajectories`` (K, N+1, 7), in one call of
        the compiled cost (STOMP's rollouts: one call instead of K)."""
        array = np.asarray(trajectories, dtype=float)
        if array.ndim != 3 or array.shape[1:] != self.problem.shape or not len(array):
            raise ValueError(
                f"trajectories must have shape (K, {self.problem.knots + 1}, 7) with K >= 1, "
                f"got {array.shape}"
            )
        if not np.isfinite(array).all():
            raise ValueError("trajectories must be finite")
        return self._evaluate(array, gradient)

    def _evaluate(self, batch: np.ndarray, gradient: bool) -> list[ObstacleTerms]:
        count, n, r = len(batch), batch.shape[1] - 1, self.resolution
        samples = np.concatenate([self._samples(knots) for knots in batch])
        out = self._mapped(gradient, len(samples))(samples.T)
        per = n * r + 1
        cost = np.asarray(out[0]).reshape(count, per) / r
        least_samples = np.asarray(out[1]).reshape(count, per)
        # the sample's interval (the knot before it) and its weight on the knot after it
        index = np.concatenate([np.repeat(np.arange(n), r), [n]])
        after = np.concatenate([np.tile(self._s, n), [0.0]])
        following = np.minimum(index + 1, n)
        spread = np.zeros((per, n + 1))  # sample costs -> knot costs, (1 − s) and s
        spread[np.arange(per), index] += 1 - after
        spread[np.arange(per), following] += after
        per_knot = cost @ spread
        grads = None
        if gradient:
            g = np.asarray(out[2]).reshape(7, count, per).transpose(1, 2, 0) / r
            grads = np.einsum("sk,csd->ckd", spread, g)
        terms = []
        for c in range(count):
            least = np.full(n + 1, np.inf)
            np.minimum.at(least, index, least_samples[c])
            knot_costs = per_knot[c]
            knot_costs.setflags(write=False)
            terms.append(
                ObstacleTerms(
                    float(cost[c].sum()), knot_costs, None if grads is None else grads[c], least
                )
            )
        return terms

    def value(self, positions) -> float:
        """``F_obs`` of knots ``positions`` (N+1, 7)."""
        return self.evaluate(positions, gradient=False).total

    def per_knot(self, positions) -> np.ndarray:
        """The per-knot costs (N+1,) of :class:`ObstacleTerms` (they sum to ``F_obs``)."""
        return self.evaluate(positions, gradient=False).per_knot

    def gradient(self, positions) -> np.ndarray:
        """``∂F_obs / ∂q_k`` (N+1, 7) of knots ``positions``."""
        return self.evaluate(positions, gradient=True).gradient

    def __repr__(self) -> str:
        return (
            f"ObstacleCost({self.problem.name!r}, epsilon={self.epsilon:g} m, "
            f"resolution={self.resolution}, rows={self.symbolic.size})"
        )


@dataclass(frozen=True, eq=False)
class TrajectoryObjective:
    """``U(Q) = smoothness_weight · smoothness(Q, order) + obstacle_weight · F_obs(Q)``.

    CHOMP's objective is ``order=1`` with ``smoothness_weight = 1`` and
    ``obstacle_weight = λ``; STOMP's is ``order=2`` (``½ θᵀRθ`` with ``R`` of the
    accelerations) with ``obstacle_weight = 1``. The grader calls it on every iterate an
    optimiser returns, with its own smoothness (``np.diff``), never the student's matrix.
    """

    obstacles: ObstacleCost
    obstacle_weight: float = 1.0
    smoothness_weight: float = 1.0
    order: int = 1

    def __post_init__(self):
        if not isinstance(self.obstacles, ObstacleCost):
            raise ValueError(
                f"obstacles must be an ObstacleCost, got {type(self.obstacles).__name__}"
            )
        for name in ("obstacle_weight", "smoothness_weight"):
            object.__setattr__(self, name, positive(getattr(self, name), name, zero=True))
        if self.order not in (1, 2):
            raise ValueError(f"order must be 1 or 2, got {self.order!r}")

    def __call__(self, positions) -> float:
        """``U`` of knots ``positions`` (N+1, 7)."""
        knots = self.obstacles.problem.check_positions(positions)
        return self.smoothness_weight * smoothness(
            knots, self.order
        ) + self.obstacle_weight * self.obstacles.value(knots)

    def along(self, iterates) -> np.ndarray:
        """``U`` of each of ``iterates`` (I, N+1, 7): the objective per iteration."""
        iterates = np.asarray(iterates, dtype=float)
        if iterates.ndim != 3:
            raise ValueError(
                f"iterates must have shape (iterations + 1, N+1, 7), got {iterates.shape}"
            )
        return np.array([self(q) for q in iterates])

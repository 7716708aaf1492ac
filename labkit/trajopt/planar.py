"""The worked 2-D example of trajectory optimisation: a path of points around discs.

The decision variables are the points ``P_0 … P_N`` of a path in the plane. The problem

    minimise   Σ_n ‖P_n − P_{n−1}‖²
    subject to P_0 = start,  P_N = goal,
               ‖P_n − c_j‖ ≥ r_j + δ    for every point n and disc j,
               ‖P_n − P_{n−1}‖ ≤ s      (optional: a bound on the step, a velocity bound)

is a non-linear programme (NLP): the cost is a convex quadratic, but each disc removes a
convex set from the plane, so the feasible set is not convex and the optimum an optimiser
reaches depends on where it starts (around a disc on the left, or on the right). The sum of
*squared* steps is minimal for a given path length when the steps are equal, so its optimum
is also the shortest path with evenly spaced points. :class:`PlanarProblem` holds the data,
makes initial guesses, and measures a path (cost, constraint violations); solving it is the
exercise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from labkit.validation import as_array, whole

__all__ = ["Disc", "PlanarProblem", "offset_disc_problem"]


@dataclass(frozen=True)
class Disc:
    """A round obstacle: ``centre`` (2,) and ``radius`` (m)."""

    centre: tuple[float, float]
    radius: float

    def __post_init__(self):
        centre = tuple(float(c) for c in np.asarray(self.centre, dtype=float).reshape(-1))
        if len(centre) != 2 or not all(math.isfinite(c) for c in centre):
            raise ValueError(f"a disc's centre must be 2 finite numbers, got {self.centre!r}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"a disc's radius must be positive, got {self.radius!r}")
        object.__setattr__(self, "centre", centre)
        object.__setattr__(self, "radius", float(self.radius))


@dataclass(frozen=True, eq=False)
class PlanarProblem:
    """The 2-D problem of the module docstring: ``knots`` = N (so N + 1 points), ``safety``
    = δ, ``max_step`` = s (None: no bound)."""

    start: np.ndarray
    goal: np.ndarray
    discs: tuple[Disc, ...] = (Disc((0.0, 0.0), 1.0),)
    safety: float = 0.1
    knots: int = 20
    max_step: float | None = None
    name: str = field(default="planar")

    def __post_init__(self):
        for which in ("start", "goal"):
            point = np.array(getattr(self, which), dtype=float)
            if point.shape != (2,) or not np.all(np.isfinite(point)):
                raise ValueError(f"{which} must be 2 finite numbers, got {getattr(self, which)!r}")
            point.setflags(write=False)
            object.__setattr__(self, which, point)
        discs = tuple(self.discs)
        if not all(isinstance(d, Disc) for d in discs):
            raise ValueError("discs must be a sequence of Disc(centre, radius)")
        object.__setattr__(self, "discs", discs)
        if not (math.isfinite(self.safety) and self.safety >= 0):
            raise ValueError(f"safety must be a distance >= 0, got {self.safety!r}")
        whole(self.knots, "knots", 2)
        if self.max_step is not None and not (math.isfinite(self.max_step) and self.max_step > 0):
            raise ValueError(f"max_step must be positive or None, got {self.max_step!r}")
        for which in ("start", "goal"):
            point = getattr(self, which)
            for d in discs:
                if np.linalg.norm(point - d.centre) < d.radius + self.safety:
                    raise ValueError(
                        f"{which} {point.tolist()} lies within the safety distance of the disc "
                        f"at {list(d.centre)} (radius {d.radius:g} + safety {self.safety:g})"
                    )
        if self.max_step is not None:
            if np.linalg.norm(self.goal - self.start) > self.knots * self.max_step:
                raise ValueError(
                    f"no path of {self.knots} steps of at most {self.max_step:g} reaches the goal "
                    f"{np.linalg.norm(self.goal - self.start):.3g} away"
                )

    # ------------------------------------------------------------ guesses
    def straight_guess(self) -> np.ndarray:
        """(N + 1, 2) evenly spaced points on the straight segment (through the discs)."""
        t = np.linspace(0.0, 1.0, self.knots + 1)[:, None]
        return self.start + t * (self.goal - self.start)

    def detour_guess(self, side: int = 1, height: float | None = None) -> np.ndarray:
        """(N + 1, 2) the straight guess bent sideways (``side`` +1: to the left of the
        direction of travel, −1: to the right) by a sine bump of ``height`` (default: the
        largest disc's radius plus twice the safety distance plus a quarter of the radius)."""
        if side not in (1, -1):
            raise ValueError(f"side must be +1 (left) or -1 (right), got {side!r}")
        if height is None:
            biggest = max((d.radius for d in self.discs), default=0.0)
            height = 1.25 * biggest + 2 * self.safety
        direction = self.goal - self.start
        normal = np.array([-direction[1], direction[0]]) / max(np.linalg.norm(direction), 1e-12)
        t = np.linspace(0.0, 1.0, self.knots + 1)[:, None]
        return self.straight_guess() + side * height * np.sin(np.pi * t) * normal

    # ------------------------------------------------------------ measures
    def _points(self, points) -> np.ndarray:
        return as_array(points, "points (the path P_0 … P_N)", (self.knots + 1, 2))

    def cost(self, points) -> float:
        """Σ_n ‖P_n − P_{n−1}‖²."""
        steps = np.diff(self._points(points), axis=0)
        return float(np.sum(steps**2))

    def length(self, points) -> float:
        return float(np.linalg.norm(np.diff(self._points(points), axis=0), axis=1).sum())

    def clearances(self, points) -> np.ndarray:
        """(N + 1, discs) ``‖P_n − c_j‖ − r_j − δ``: ≥ 0 where the constraint holds."""
        p = self._points(points)
        if not self.discs:
            return np.zeros((len(p), 0))
        centres = np.array([d.centre for d in self.discs])
        radii = np.array([d.radius for d in self.discs])
        return np.linalg.norm(p[:, None] - centres[None], axis=2) - radii - self.safety

    def violations(self, points, tolerance: float = 1e-6) -> list[str]:
        """Every constraint the path breaks by more than ``tolerance``, as sentences."""
        p = self._points(points)
        found = []
        for which, k in (("start", 0), ("goal", -1)):
            gap = float(np.linalg.norm(p[k] - getattr(self, which)))
            if gap > tolerance:
                found.append(f"P_{0 if k == 0 else self.knots} is {gap:.3g} from the {which}")
        clear = self.clearances(p)
        for n, j in zip(*np.nonzero(clear < -tolerance), strict=True):
            d = self.discs[j]
            found.append(
                f"P_{n} = ({p[n, 0]:.3f}, {p[n, 1]:.3f}) is {-clear[n, j]:.3g} too close to the "
                f"disc at ({d.centre[0]:g}, {d.centre[1]:g}) (needs ‖P_n − c‖ ≥ r + δ = "
                f"{d.radius + self.safety:g})"
            )
        if self.max_step is not None:
            steps = np.linalg.norm(np.diff(p, axis=0), axis=1)
            for n in np.flatnonzero(steps > self.max_step + tolerance):
                found.append(
                    f"step {n + 1} (P_{n} → P_{n + 1}) is {steps[n]:.3g} long, more than "
                    f"max_step = {self.max_step:g}"
                )
        return found


def offset_disc_problem(
    radius: float = 1.0, safety: float = 0.1, knots: int = 20, offset: float = 0.3
) -> PlanarProblem:
    """The notebook's worked example: from (−2, 0) to (2, 0) around one disc of ``radius``
    centred ``offset`` above the straight line, so the way below is the shorter one."""
    return PlanarProblem(
        np.array([-2.0, 0.0]),
        np.array([2.0, 0.0]),
        (Disc((0.0, offset), radius),),
        safety=safety,
        knots=int(knots),
        name="offset disc",
    )

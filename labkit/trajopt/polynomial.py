"""Joint-space polynomials: evaluation of one segment and of a piecewise trajectory.

A segment of duration ``T`` is ``q(t) = Σ_i a_i t^i`` for ``0 ≤ t ≤ T``, with the
coefficients ``a_i`` as the rows of an array (order + 1, dof), lowest power first — the
layout the exercises' ``cubic_coefficients`` and ``quintic_coefficients`` return. Its
derivatives are polynomials too: ``q̇(t) = Σ_i i a_i t^(i−1)`` and so on, which
:class:`Polynomial` evaluates exactly (no finite differences). A
:class:`PiecewisePolynomial` strings segments end to end (via points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labkit.returns import register_return_type
from labkit.validation import whole

__all__ = ["Polynomial", "PiecewisePolynomial"]


def _times(t) -> tuple[np.ndarray, bool]:
    array = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"times must be finite, got {t!r}")
    return np.atleast_1d(array), array.ndim == 0


class _Profile:
    """What a trajectory in time offers once it has ``derivative(times, order)`` and
    ``duration``: position, velocity, acceleration, jerk and samples."""

    duration: float

    def derivative(self, times, order: int = 0) -> np.ndarray:
        raise NotImplementedError

    def position(self, times) -> np.ndarray:
        return self.derivative(times, 0)

    def velocity(self, times) -> np.ndarray:
        return self.derivative(times, 1)

    def acceleration(self, times) -> np.ndarray:
        return self.derivative(times, 2)

    def jerk(self, times) -> np.ndarray:
        return self.derivative(times, 3)

    def sample(self, count: int = 101) -> tuple[np.ndarray, np.ndarray]:
        """``count`` evenly spaced times from 0 to the duration, and the positions there."""
        times = np.linspace(0.0, self.duration, int(count))
        return times, self.position(times)


@dataclass(frozen=True, eq=False)
class Polynomial(_Profile):
    """One segment ``q(t) = Σ_i coefficients[i] t^i`` on ``0 ≤ t ≤ duration``.

    ``coefficients`` (order + 1, dof), lowest power first. Evaluation outside
    ``[0, duration]`` is a ValueError (a trajectory does not extrapolate).
    """

    coefficients: np.ndarray
    duration: float

    def __post_init__(self):
        coefficients = np.array(self.coefficients, dtype=float)
        if coefficients.ndim == 1:
            coefficients = coefficients[:, None]
        if coefficients.ndim != 2 or len(coefficients) < 1:
            raise ValueError(
                "coefficients must be an array (order + 1, dof), lowest power first, got shape "
                f"{np.shape(self.coefficients)}"
            )
        if not np.all(np.isfinite(coefficients)):
            raise ValueError("coefficients must be finite")
        duration = float(self.duration)
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(
                f"duration must be a positive number of seconds, got {self.duration!r}"
            )
        coefficients.setflags(write=False)
        object.__setattr__(self, "coefficients", coefficients)
        object.__setattr__(self, "duration", duration)

    @property
    def order(self) -> int:
        return len(self.coefficients) - 1

    @property
    def dof(self) -> int:
        return self.coefficients.shape[1]

    def derivative(self, times, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative at ``times`` (scalar → (dof,), array → (T, dof))."""
        t, scalar = _times(times)
        if np.any(t < -1e-12) or np.any(t > self.duration + 1e-12):
            raise ValueError(f"times must lie in [0, {self.duration:g}] s, got {times!r}")
        order = whole(order, "order", 0)
        a = self.coefficients
        # d^order/dt^order t^i = i!/(i - order)! t^(i - order)
        powers = np.arange(order, len(a))
        factor = np.ones(len(powers))
        for k in range(order):
            factor *= powers - k
        values = (t[:, None] ** (powers - order)[None, :] * factor) @ a[order:]
        if not len(powers):
            values = np.zeros((len(t), self.dof))
        return values[0] if scalar else values


@dataclass(frozen=True, eq=False)
class PiecewisePolynomial(_Profile):
    """Segments played one after the other: segment ``k`` runs from ``start_times[k]`` to
    ``start_times[k] + segments[k].duration``. ``times`` of the via points are
    :attr:`knot_times`."""

    segments: tuple[Polynomial, ...]

    def __post_init__(self):
        segments = tuple(self.segments)
        if not segments or not all(isinstance(s, Polynomial) for s in segments):
            raise ValueError("segments must be a non-empty sequence of Polynomial")
        if len({s.dof for s in segments}) != 1:
            raise ValueError("every segment must have the same number of joints")
        object.__setattr__(self, "segments", segments)

    @property
    def knot_times(self) -> np.ndarray:
        """(K + 1,) the times where the segments meet, from 0 to :attr:`duration`."""
        return np.concatenate([[0.0], np.cumsum([s.duration for s in self.segments])])

    @property
    def duration(self) -> float:
        return float(self.knot_times[-1])

    @property
    def dof(self) -> int:
        return self.segments[0].dof

    def derivative(self, times, order: int = 0) -> np.ndarray:
        """The ``order``-th derivative at ``times``; at a knot, the segment that starts there
        (the last one at the end)."""
        t, scalar = _times(times)
        knots = self.knot_times
        if np.any(t < -1e-12) or np.any(t > knots[-1] + 1e-12):
            raise ValueError(f"times must lie in [0, {knots[-1]:g}] s, got {times!r}")
        index = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(self.segments) - 1)
        out = np.empty((len(t), self.dof))
        for k in np.unique(index):
            rows = index == k
            local = np.clip(t[rows] - knots[k], 0.0, self.segments[k].duration)
            out[rows] = self.segments[k].derivative(local, order)
        return out[0] if scalar else out


def _polynomial_from_plain(coefficients, duration) -> Polynomial:
    if not isinstance(coefficients, np.ndarray) or not isinstance(duration, int | float):
        raise TypeError("a Polynomial is a coefficient array and a duration")
    return Polynomial(coefficients, duration)


def _piecewise_from_plain(coefficients, durations) -> PiecewisePolynomial:
    if not isinstance(coefficients, list) or not isinstance(durations, list):
        raise TypeError("a PiecewisePolynomial is a list of coefficient arrays and of durations")
    if len(coefficients) != len(durations):
        raise ValueError("a PiecewisePolynomial needs one duration per segment")
    return PiecewisePolynomial(
        tuple(_polynomial_from_plain(a, t) for a, t in zip(coefficients, durations, strict=True))
    )


register_return_type(
    Polynomial, "polynomial", lambda p: (p.coefficients.copy(), p.duration), _polynomial_from_plain
)
register_return_type(
    PiecewisePolynomial,
    "piecewise_polynomial",
    lambda p: ([s.coefficients.copy() for s in p.segments], [s.duration for s in p.segments]),
    _piecewise_from_plain,
)

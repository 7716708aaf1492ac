"""Figures of notebook 03's polynomial trajectories: joint-space profiles, time scaling and
Cartesian lines. Every ``plot_*`` function returns its matplotlib Figure (drawn into ``figure``
when one is given, else a new pyplot figure), so a test can read back what it drew.

* :func:`plot_profiles` — position, velocity, acceleration and jerk of one joint against time
  for labelled polynomials (cubic against quintic, via points marked). A rest-to-rest motion is
  drawn with a short rest before and after it, so a jump of the acceleration (a cubic starts
  with ``q̈(0) = 6 D / T²`` ≠ 0) shows as a step, and the unbounded jerk there as a dotted line;
* :func:`plot_time_scaling` — ``|q̇_j| / v_j`` and ``|q̈_j| / a_j`` of every joint over time,
  the limit at 1, and which joint and which limit binds (:func:`limit_ratios`, exact peaks);
* :func:`plot_cartesian_line` — the hand's position and orientation error along a
  :class:`~labkit.trajopt.CartesianLine` and the manipulability at each target, and where the
  line stopped.

The 2-D optimisation's figures and explorer are in :mod:`labkit.trajopt.views.planar`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure
from numpy.polynomial import polynomial as P
from scipy.spatial.transform import Rotation

from labkit.trajopt import CartesianLine, PiecewisePolynomial, Polynomial
from labkit.trajopt.cartesian import manipulability
from labkit.validation import whole

__all__ = [
    "LimitRatios",
    "limit_ratios",
    "plot_cartesian_line",
    "plot_profiles",
    "plot_time_scaling",
]

Trajectory = Polynomial | PiecewisePolynomial

_QUANTITIES = ("position", "velocity", "acceleration", "jerk")
_UNITS = ("rad", "rad/s", "rad/s²", "rad/s³")


def _figure(figure: Figure | None, figsize: tuple[float, float]) -> Figure:
    """``figure``, else a new pyplot figure of ``figsize`` (:mod:`labkit.trajopt.views.planar`
    draws with it too)."""
    if figure is not None:
        return figure
    import matplotlib.pyplot as plt

    return plt.figure(figsize=figsize)


def _segments(trajectory: Trajectory) -> tuple[tuple[Polynomial, ...], np.ndarray]:
    """The segments of ``trajectory`` and their start times."""
    if isinstance(trajectory, Polynomial):
        return (trajectory,), np.zeros(1)
    if isinstance(trajectory, PiecewisePolynomial):
        return trajectory.segments, trajectory.knot_times[:-1]
    raise ValueError(
        f"a trajectory must be a labkit.trajopt.Polynomial or PiecewisePolynomial, got "
        f"{type(trajectory).__name__}"
    )


# ------------------------------------------------------------ profiles
def _jumps(trajectory: Trajectory, before: bool, after: bool) -> list[float]:
    """Times where the acceleration jumps: interior knots, and the ends held at rest."""
    segments, starts = _segments(trajectory)
    times = []
    scale = 1.0 + max(np.abs(s.coefficients).max() for s in segments)
    if before and np.abs(segments[0].acceleration(0.0)).max() > 1e-9 * scale:
        times.append(0.0)
    for k in range(1, len(segments)):
        left = segments[k - 1].acceleration(segments[k - 1].duration)
        if np.abs(segments[k].acceleration(0.0) - left).max() > 1e-9 * scale:
            times.append(float(starts[k]))
    end = segments[-1].acceleration(segments[-1].duration)
    if after and np.abs(end).max() > 1e-9 * scale:
        times.append(float(trajectory.duration))
    return times


def _joint_profile(
    trajectory: Trajectory, joint: int, samples: int, before: float, after: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pieces (times (n,), values (n, 4)) of the position … jerk of ``joint``: the rest before,
    each segment, the rest after."""
    segments, starts = _segments(trajectory)
    pieces = []
    first = np.array([segments[0].position(0.0)[joint], 0.0, 0.0, 0.0])
    if before > 0:
        pieces.append((np.array([-before, 0.0]), np.tile(first, (2, 1))))
    count = max(2, int(np.ceil(samples / len(segments))))
    for segment, start in zip(segments, starts, strict=True):
        local = np.linspace(0.0, segment.duration, count)
        values = np.column_stack([segment.derivative(local, k)[:, joint] for k in range(4)])
        pieces.append((start + local, values))
    if after > 0:
        last = np.array([segments[-1].position(segments[-1].duration)[joint], 0.0, 0.0, 0.0])
        end = trajectory.duration
        pieces.append((np.array([end, end + after]), np.tile(last, (2, 1))))
    return pieces


def plot_profiles(
    polynomials: Mapping[str, Trajectory],
    joint: int = 0,
    rest: float | None = None,
    samples: int = 201,
    figure: Figure | None = None,
) -> Figure:
    """Position, velocity, acceleration and jerk of ``joint`` against time, one column per
    quantity and one line per labelled trajectory; the via points of a
    :class:`~labkit.trajopt.PiecewisePolynomial` are marked on its position.

    An end where a trajectory is at rest (``q̇ = 0``) is drawn held for ``rest`` seconds
    (default 10 % of the longest duration; 0: none), because that is where it comes from and
    goes to: an acceleration that is not 0 there is a jump, drawn as a step, and the jerk is
    unbounded at that instant (a Dirac impulse), drawn as a dotted vertical line in the jerk
    column — as at every via point where two cubics meet with different accelerations. The
    jerk's line is broken at those instants; between them it is the polynomial's own.
    """
    if not polynomials:
        raise ValueError("plot_profiles needs at least one labelled trajectory")
    dof = {_segments(p)[0][0].dof for p in polynomials.values()}
    if len(dof) != 1:
        raise ValueError(f"the trajectories have different numbers of joints: {sorted(dof)}")
    (dof,) = dof
    joint = whole(joint, "joint (an index)", 0, most=dof - 1)
    longest = max(p.duration for p in polynomials.values())
    rest = 0.1 * longest if rest is None else float(rest)
    if not rest >= 0:
        raise ValueError(f"rest must be a number of seconds >= 0, got {rest!r}")
    figure = _figure(figure, (13, 3.2))
    axes = figure.subplots(1, 4)
    impulse_labelled = via_labelled = False
    for index, (label, trajectory) in enumerate(polynomials.items()):
        colour = f"C{index}"
        at_rest = [
            np.abs(trajectory.velocity(t)[joint]) <= 1e-12 for t in (0.0, trajectory.duration)
        ]
        before, after = (rest if still else 0.0 for still in at_rest)
        pieces = _joint_profile(trajectory, joint, samples, before, after)
        times = np.concatenate([t for t, _ in pieces])
        values = np.concatenate([v for _, v in pieces])
        for column in range(3):  # continuous lines: a jump of q̈ is a step
            axes[column].plot(times, values[:, column], color=colour, label=label)
        broken_t = np.concatenate([np.append(t, np.nan) for t, _ in pieces])
        broken_j = np.concatenate([np.append(v[:, 3], np.nan) for _, v in pieces])
        axes[3].plot(broken_t, broken_j, color=colour, label=label)
        for t in _jumps(trajectory, before > 0, after > 0):
            text = "q̈ jumps: jerk unbounded" if not impulse_labelled else None
            axes[3].axvline(t, color=colour, ls=":", lw=1.5, label=text)
            impulse_labelled = True
        if isinstance(trajectory, PiecewisePolynomial):
            knots = trajectory.knot_times
            axes[0].plot(
                knots,
                trajectory.position(knots)[:, joint],
                "o",
                color=colour,
                label="via points" if not via_labelled else "_nolegend_",
            )
            via_labelled = True
    for ax, name, unit in zip(axes, _QUANTITIES, _UNITS, strict=True):
        ax.set(title=name, xlabel="t (s)", ylabel=unit)
        ax.axhline(0.0, color="0.7", lw=0.6, zorder=0)
    axes[0].legend(fontsize=8)
    if impulse_labelled:
        axes[3].legend(fontsize=8)
    figure.suptitle(f"joint {joint + 1}", fontsize=10)
    figure.tight_layout()
    return figure


# ------------------------------------------------------------ time scaling
def _peaks(trajectory: Trajectory, order: int) -> np.ndarray:
    """(dof,) ``max_t |d^order q_j / dt^order|`` over the whole trajectory, exactly: at the
    ends of each segment and where the next derivative has a root inside it."""
    segments, _ = _segments(trajectory)
    peaks = np.zeros(segments[0].dof)
    for segment in segments:
        for j in range(segment.dof):
            c = (
                P.polyder(segment.coefficients[:, j], order)
                if order
                else segment.coefficients[:, j]
            )
            candidates = [0.0, segment.duration]
            slope = P.polyder(c)
            if np.any(slope != 0):
                roots = P.polyroots(slope)
                real = roots.real[np.abs(roots.imag) <= 1e-9 * (1 + np.abs(roots.real))]
                candidates += [t for t in real if 0.0 < t < segment.duration]
            peaks[j] = max(peaks[j], np.abs(P.polyval(np.array(candidates), c)).max())
    return peaks


@dataclass(frozen=True)
class LimitRatios:
    """Peak ``|q̇_j| / v_j`` and ``|q̈_j| / a_j`` of a trajectory, per joint
    (:func:`limit_ratios`)."""

    velocity: np.ndarray
    acceleration: np.ndarray

    @property
    def binding(self) -> tuple[int, str, float]:
        """(joint index, "velocity" or "acceleration", ratio) of the largest ratio."""
        v, a = int(np.argmax(self.velocity)), int(np.argmax(self.acceleration))
        if self.velocity[v] >= self.acceleration[a]:
            return v, "velocity", float(self.velocity[v])
        return a, "acceleration", float(self.acceleration[a])

    @property
    def within(self) -> bool:
        """Whether every joint keeps both limits (to 1e-9)."""
        return bool(max(self.velocity.max(), self.acceleration.max()) <= 1 + 1e-9)

    def __str__(self) -> str:
        joint, which, ratio = self.binding
        return f"joint {joint + 1}'s {which} binds: its peak is {100 * ratio:.1f} % of the limit"


def _limits(values, dof: int, name: str) -> np.ndarray:
    limits = np.asarray(values, dtype=float)
    if limits.ndim == 0:
        limits = np.full(dof, float(limits))
    if limits.shape != (dof,) or not np.all(np.isfinite(limits) & (limits > 0)):
        raise ValueError(
            f"{name} must be a positive number or {dof} positive numbers, got {values!r}"
        )
    return limits


def limit_ratios(trajectory: Trajectory, velocity_limits, acceleration_limits) -> LimitRatios:
    """The peaks of ``|q̇_j|`` and ``|q̈_j|`` over ``trajectory`` as fractions of the joints'
    limits (a number for all joints, or one per joint). Peaks are exact (the polynomials'
    extrema), so a minimum-duration profile reaches 1 on its binding joint to rounding."""
    dof = _segments(trajectory)[0][0].dof
    v = _limits(velocity_limits, dof, "velocity_limits")
    a = _limits(acceleration_limits, dof, "acceleration_limits")
    return LimitRatios(_peaks(trajectory, 1) / v, _peaks(trajectory, 2) / a)


def plot_time_scaling(
    trajectory: Trajectory,
    velocity_limits,
    acceleration_limits,
    samples: int = 401,
    figure: Figure | None = None,
) -> Figure:
    """``|q̇_j(t)| / v_j`` (left) and ``|q̈_j(t)| / a_j`` (right) for every joint over the
    trajectory, the limit at 1 dashed; the title names the joint and the limit that bind (the
    largest exact peak, :func:`limit_ratios`). A profile scaled to its minimum duration touches
    1 on that joint and stays below elsewhere; a shorter one crosses it."""
    ratios = limit_ratios(trajectory, velocity_limits, acceleration_limits)
    dof = len(ratios.velocity)
    v = _limits(velocity_limits, dof, "velocity_limits")
    a = _limits(acceleration_limits, dof, "acceleration_limits")
    t = np.linspace(0.0, trajectory.duration, int(samples))
    figure = _figure(figure, (11, 3.4))
    left, right = figure.subplots(1, 2, sharey=True)
    joint, which, peak = ratios.binding
    for j in range(dof):
        style = dict(color=f"C{j}", label=f"joint {j + 1}", lw=2.2 if j == joint else 1.0)
        left.plot(t, np.abs(trajectory.velocity(t)[:, j]) / v[j], **style)
        right.plot(t, np.abs(trajectory.acceleration(t)[:, j]) / a[j], **style)
    for ax, name, worst in (
        (left, "|q̇| / velocity limit", ratios.velocity),
        (right, "|q̈| / acceleration limit", ratios.acceleration),
    ):
        ax.axhline(1.0, color="k", ls="--", lw=1.0, label="limit")
        k = int(np.argmax(worst))
        ax.set(xlabel="t (s)", title=f"{name}: joint {k + 1} peaks at {100 * worst[k]:.1f} %")
    left.set_ylabel("fraction of the limit")
    right.legend(fontsize=7, ncol=2)
    verdict = "within every limit" if ratios.within else "BREAKS a limit"
    figure.suptitle(
        f"T = {trajectory.duration:.4g} s: joint {joint + 1}'s {which} binds "
        f"({100 * peak:.1f} %) — {verdict}",
        fontsize=10,
    )
    figure.tight_layout()
    return figure


# ------------------------------------------------------------ Cartesian lines
def plot_cartesian_line(
    arm,
    line: CartesianLine,
    q_start=None,
    tolerance: float | None = None,
    figure: Figure | None = None,
) -> Figure:
    """Along the line (distance from its start, in cm): the hand's position error
    ``‖x(q_k) − x_k‖`` (mm), its orientation error (the angle of ``R(q_k)ᵀ R_0``, degrees) and
    the manipulability ``√det(J Jᵀ)`` at each configuration found, re-measured with ``arm``'s
    forward kinematics. ``R_0`` is the hand's orientation at ``q_start`` (default: at the
    first configuration). An incomplete line gets a red dashed line at the first target not
    reached and its reason in the title; ``tolerance`` (the 6-D error's bound) is dotted."""
    if not isinstance(line, CartesianLine):
        raise ValueError(f"line must be a labkit.trajopt.CartesianLine, got {type(line).__name__}")
    qs = line.configurations
    if q_start is None and not len(qs):
        raise ValueError("the line has no configuration: pass q_start for its orientation")
    _, r0 = arm.fk(qs[0] if q_start is None else q_start)
    along = 100 * np.linalg.norm(line.targets - line.targets[0], axis=1)
    reached = along[: len(qs)]
    position, turn, measure = [], [], []
    for q, target in zip(qs, line.targets, strict=False):
        x, r = arm.fk(q)
        position.append(1e3 * np.linalg.norm(x - target))
        turn.append(np.degrees(Rotation.from_matrix(r.T @ r0).magnitude()))
        measure.append(manipulability(arm, q))
    figure = _figure(figure, (12, 3.2))
    axes = figure.subplots(1, 3, sharex=True)
    for ax, values, title, unit in (
        (axes[0], position, "position error", "mm"),
        (axes[1], turn, "orientation error", "degrees"),
        (axes[2], measure, "manipulability √det(J Jᵀ)", ""),
    ):
        ax.plot(reached, values, ".-", color="tab:blue")
        ax.set(title=title, xlabel="distance along the line (cm)", ylabel=unit)
        ax.set_xlim(0.0, max(along[-1], 1e-6))
    axes[2].set_ylim(bottom=0.0)
    if tolerance is not None:
        axes[0].axhline(1e3 * tolerance, color="0.5", ls=":", label="tolerance")
        axes[1].axhline(np.degrees(tolerance), color="0.5", ls=":", label="tolerance")
        axes[0].legend(fontsize=8)
    if line.complete:
        title = f"complete: all {len(line.targets)} targets reached"
    else:
        for ax in axes:
            ax.axvline(along[len(qs)], color="tab:red", ls="--", label="stopped here")
        axes[2].legend(fontsize=8)
        title = f"stopped after {len(qs)} of {len(line.targets)} targets: {line.reason}"
    figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    return figure

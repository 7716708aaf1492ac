"""The grader's re-check of a Franka trajectory, and the samples it checks between the knots.

:func:`verify_trajectory` checks knots ``q_0 … q_N`` against a
:class:`~labkit.trajopt.problem.TrajectoryProblem` under the discrete model of
:mod:`labkit.trajopt.problem` (central differences, rest before and after, torques by
``mj_inverse`` at every knot) and says what is wrong in sentences a student can act on.
Collisions are checked with MuJoCo's own geometry at ``resolution`` points per
interval along the straight joint-space segments, ten times finer than the
trajectory's own time resolution by default: an optimiser that keeps only its knots
clear can pass a link through a thin obstacle between two of them, and the grader
must see that (a 2 mm wall, 15 cm high, crossed in one 0.6 s interval of the tests:
both knots free, 6 of the 10 samples between them in collision).

:func:`sample_trajectory` gives those samples (:class:`TrajectorySamples`); the comparison
table's numbers, measured at the same samples, are :mod:`~labkit.trajopt.report`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from labkit.trajopt.problem import (
    TrajectoryProblem,
    finite_differences,
    interval_velocities,
    joint_label,
    penetrations,
)
from labkit.validation import format_q, whole

__all__ = ["TrajectorySamples", "sample_trajectory", "verify_trajectory"]


@dataclass(frozen=True, eq=False)
class TrajectorySamples:
    """Configurations along the straight segments between the knots, in time order.

    Interval ``k`` contributes ``q_k + (i / r)(q_{k+1} − q_k)`` at ``t = (k + i / r)·dt``
    for ``i = 0 … r−1`` (``r`` = resolution); the last knot ``q_N`` ends the list, so
    there are ``N·r + 1`` samples and every knot is one of them.
    """

    times: np.ndarray  # (N·r + 1,)
    configurations: np.ndarray  # (N·r + 1, 7)
    intervals: np.ndarray  # (N·r + 1,) the interval of each sample; N for the last knot
    resolution: int

    def is_knot(self, index: int) -> bool:
        return index % self.resolution == 0


def _resolution(resolution) -> int:
    return whole(resolution, "resolution (points per interval)")


def sample_trajectory(
    problem: TrajectoryProblem, positions, resolution: int = 10
) -> TrajectorySamples:
    """The configurations the collision check and the clearance look at (see
    :class:`TrajectorySamples`)."""
    positions = problem.check_positions(positions)
    r = _resolution(resolution)
    n = problem.knots
    fractions = np.arange(r) / r
    steps = np.diff(positions, axis=0)
    inner = positions[:-1, None, :] + fractions[None, :, None] * steps[:, None, :]
    configurations = np.concatenate([inner.reshape(n * r, 7), positions[-1:]])
    intervals = np.append(np.repeat(np.arange(n), r), n)
    times = np.append(
        (np.arange(n)[:, None] + fractions[None, :]).ravel() * problem.dt, problem.duration
    )
    return TrajectorySamples(times, configurations, intervals, r)


# ----------------------------------------------------------------- messages
def _time_format(problem: TrajectoryProblem, resolution: int = 1):
    """``t`` in seconds with enough decimals to tell the checked times apart."""
    step = problem.dt / resolution
    decimals = min(4, max(2, math.ceil(-math.log10(step)) if step < 1 else 2))
    return lambda t: f"{t:.{decimals}f}"


def _capped(reports: list[str], total: int, what: str, worst: str = "") -> list[str]:
    """``reports`` plus one line for the ``total − len(reports)`` left out."""
    more = total - len(reports)
    if more <= 0:
        return reports
    return reports + [f"... and {more} more {what}{worst}"]


def _num(x: float, digits: int = 3) -> str:
    """``x`` to about ``digits`` significant figures, never in exponent notation."""
    magnitude = abs(float(x))
    places = digits - 1 - math.floor(math.log10(magnitude)) if magnitude > 0 else digits
    return f"{x:.{max(0, places)}f}"


def _over_limit(values: np.ndarray, limits: np.ndarray, rtol: float) -> np.ndarray:
    """(k, j) pairs, in time order, where ``|values[k, j]| > limits[j]`` beyond ``rtol``."""
    return np.argwhere(np.abs(values) > limits * (1 + rtol))


def _limit_messages(
    values: np.ndarray,
    limits: np.ndarray,
    rtol: float,
    sentence,
    what: str,
    index: str,
    unit: str,
    max_reports: int,
) -> list[str]:
    """One sentence per (k, j) over its limit (the first ``max_reports``) and a count of the
    rest that names the worst."""
    over = _over_limit(values, limits, rtol)
    if not len(over):
        return []
    reports = [sentence(int(k), int(j)) for k, j in over[:max_reports]]
    ratios = np.abs(values[over[:, 0], over[:, 1]]) / limits[over[:, 1]]
    k, j = over[int(np.argmax(ratios))]
    worst = (
        f" (the worst: {_num(abs(values[k, j]))} {unit} at {index} {k}, "
        f"{ratios.max():.3g}× its limit)"
    )
    return _capped(reports, len(over), f"{what} over their limits", worst)


def _collision_messages(
    problem: TrajectoryProblem, samples: TrajectorySamples, max_reports: int
) -> list[str]:
    """One sentence per run of consecutive colliding samples (first ``max_reports``)."""
    arm = problem.arm
    flags = arm.in_collision_batch(samples.configurations)
    hits = np.flatnonzero(flags)
    if not len(hits):
        return []
    obstacles = set(arm.obstacle_names())
    clock = _time_format(problem, samples.resolution)
    # runs of consecutive colliding samples: one collision event each
    breaks = np.flatnonzero(np.diff(hits) > 1)
    runs = np.split(hits, breaks + 1)
    events = []
    for run in runs:
        pairs: dict[tuple[str, str], float] = {}
        for index in run:
            for pair, depth in penetrations(arm, samples.configurations[index]).items():
                pairs[pair] = max(pairs.get(pair, 0.0), depth)
        if pairs:  # contacts that only touch (depth 0) are not collisions
            events.append((run, pairs))
    reports = []
    for run, pairs in events[:max_reports]:
        first, last = int(run[0]), int(run[-1])
        interval_a, interval_b = int(samples.intervals[first]), int(samples.intervals[last])
        if first == last:
            where = f"at t = {clock(samples.times[first])} s"
        else:
            where = f"from t = {clock(samples.times[first])} s to {clock(samples.times[last])} s"
        if interval_a == problem.knots:
            span = f"knot {problem.knots}"
        elif interval_a == interval_b:
            span = f"interval {interval_a}"
        else:
            span = f"intervals {interval_a}–{interval_b}"
        if all(not samples.is_knot(int(i)) for i in run):
            span += ", between the knots"
        ordered = sorted(pairs.items(), key=lambda item: -item[1])
        texts = []
        for (a, b), depth in ordered[:3]:
            self_hit = b not in obstacles
            texts.append(
                f"{a} and {b}{' (the arm hits itself)' if self_hit else ''}, "
                f"{1000 * depth:.1f} mm deep"
            )
        if len(ordered) > 3:
            more = len(ordered) - 3
            texts.append(f"{more} more geom pair{'s' if more > 1 else ''}")
        reports.append(f"collision {where} ({span}) between " + "; ".join(texts))
    return _capped(reports, len(events), "collisions")


def verify_trajectory(
    problem: TrajectoryProblem,
    positions: object,
    resolution: int = 10,
    tol: float = 1e-6,
    max_reports: int = 3,
) -> list[str]:
    """Everything wrong with knots ``positions`` as a solution of ``problem``; [] if valid.

    In this order: the shape and finiteness of the array (nothing else is checked
    without them); the start (``q_0`` equal to ``problem.start`` to ``tol`` rad in every
    joint); the goal (the hand at ``q_N`` in ``problem.goal``); the joint limits (to
    ``tol`` rad); the interval velocities; the knot torques (``mj_inverse`` on the
    central differences of :func:`~labkit.trajopt.problem.finite_differences`); the
    torque rates; collisions at ``resolution`` points per interval (MuJoCo's contacts:
    any penetration). Velocity, torque and torque-rate limits hold to a relative
    ``tol``, a solver's constraint tolerance and far below anything that matters
    physically. Each kind reports at most ``max_reports`` sentences and one more line
    that counts the rest and names the worst.
    """
    if not isinstance(problem, TrajectoryProblem):
        raise ValueError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    resolution = _resolution(resolution)
    tol = float(tol)
    if not (math.isfinite(tol) and tol >= 0):
        raise ValueError(f"tol must be >= 0, got {tol!r}")
    whole(max_reports, "max_reports")

    shape = problem.shape
    if positions is None:
        return [f"no trajectory was returned (got None); expected an array of shape {shape}"]
    try:
        array = np.array(positions)
        if array.dtype.kind not in "biuf":
            return [
                f"the trajectory must be an array of shape {shape} of real numbers, got "
                f"{type(positions).__name__} converting to dtype {array.dtype}"
            ]
        knots = np.array(array, dtype=float)
    except Exception as error:  # anything a weird object raises is the submission's fault
        return [
            f"the trajectory must be an array of shape {shape}; converting "
            f"{type(positions).__name__} failed: {type(error).__name__}: {error}"
        ]
    if knots.shape != shape:
        return [
            f"the trajectory must have shape {shape} ({problem.knots + 1} knots q_0 … "
            f"q_{problem.knots} of 7 joint angles), got shape {knots.shape}"
        ]
    bad = np.flatnonzero(~np.isfinite(knots).all(axis=1))
    if len(bad):
        return [f"knots {bad[:10].tolist()} contain NaN or inf"]

    arm, dt = problem.arm, problem.dt
    clock = _time_format(problem)
    problems: list[str] = []

    offset = knots[0] - problem.start
    if not np.all(np.abs(offset) <= tol):
        j = int(np.argmax(np.abs(offset)))
        problems.append(
            f"the trajectory starts at q_0 = {format_q(knots[0])}, not at the start "
            f"{format_q(problem.start)} ({joint_label(arm, j)} is off by {abs(offset[j]):.3g} rad; "
            f"tolerance {tol:g})"
        )

    missed = problem.goal.violation(arm, knots[-1])
    if missed is not None:
        problems.append(f"the last knot q_{problem.knots} does not reach the goal: {missed}")

    below = knots < problem.lower - tol
    above = knots > problem.upper + tol
    outside = np.argwhere(below | above)
    reports = []
    for k, j in outside[:max_reports]:
        side, limit = (
            ("below its lower", problem.lower[j])
            if below[k, j]
            else (
                "above its upper",
                problem.upper[j],
            )
        )
        reports.append(
            f"knot {k} (t = {clock(k * dt)} s): {joint_label(arm, j)} = {knots[k, j]:.4g} rad "
            f"is {side} limit {limit:.4g} rad by {abs(knots[k, j] - limit):.3g} rad"
        )
    problems += _capped(reports, len(outside), "knots outside the joint limits")

    velocities = interval_velocities(knots, dt)
    limits = problem.velocity_limits
    problems += _limit_messages(
        velocities,
        limits,
        tol,
        lambda k, j: (
            f"interval {k} (t = {clock(k * dt)}–{clock((k + 1) * dt)} s): {joint_label(arm, j)} "
            f"moves at {_num(abs(velocities[k, j]))} rad/s, above its {limits[j]:g} rad/s "
            f"limit by {_num(abs(velocities[k, j]) - limits[j])} rad/s"
        ),
        "interval velocities",
        "interval",
        "rad/s",
        max_reports,
    )

    velocities_k, accelerations = finite_differences(knots, dt)
    torques = arm.inverse_dynamics_batch(knots, velocities_k, accelerations)
    limits_tau = problem.torque_limits
    problems += _limit_messages(
        torques,
        limits_tau,
        tol,
        lambda k, j: (
            f"knot {k} (t = {clock(k * dt)} s): {joint_label(arm, j)} needs "
            f"τ = {torques[k, j]:.1f} N·m, which exceeds the "
            f"±{limits_tau[j]:g} N·m limit by "
            f"{abs(torques[k, j]) - limits_tau[j]:.1f} N·m"
        ),
        "knot torques",
        "knot",
        "N·m",
        max_reports,
    )

    rates = np.diff(torques, axis=0) / dt
    limits_rate = problem.torque_rate_limits
    problems += _limit_messages(
        rates,
        limits_rate,
        tol,
        lambda k, j: (
            f"interval {k} (t = {clock(k * dt)}–{clock((k + 1) * dt)} s): the torque of "
            f"{joint_label(arm, j)} changes at {_num(rates[k, j])} N·m/s, beyond the "
            f"±{limits_rate[j]:g} N·m/s limit by {_num(abs(rates[k, j]) - limits_rate[j])} N·m/s"
        ),
        "interval torque rates",
        "interval",
        "N·m/s",
        max_reports,
    )

    samples = sample_trajectory(problem, knots, resolution)
    problems += _collision_messages(problem, samples, max_reports)
    return problems

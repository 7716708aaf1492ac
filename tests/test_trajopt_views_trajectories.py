# labkit: instructor-only
# (it draws the reference's profiles and Cartesian lines from solutions/)
"""labkit.trajopt.views.trajectories: the figures of notebook 03's polynomial trajectories draw the data
they are given."""

from __future__ import annotations

import functools

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _figures import lines  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import labkit  # noqa: E402
from labkit.trajopt import Polynomial  # noqa: E402
from labkit.trajopt.cartesian import manipulability  # noqa: E402
from labkit.trajopt.views import trajectories as tr  # noqa: E402
from solutions import trajopt as reference  # noqa: E402

# rest-to-rest from 0 to 1 rad in 2 s, written out: 3 s² − 2 s³ and 10 s³ − 15 s⁴ + 6 s⁵ (s = t/2)
CUBIC = Polynomial(np.array([0.0, 0.0, 3 / 4, -2 / 8]), 2.0)
QUINTIC = Polynomial(np.array([0.0, 0.0, 0.0, 10 / 8, -15 / 16, 6 / 32]), 2.0)


def _impulses(ax):
    """The dotted vertical lines of the jerk column (x constant)."""
    return [line for line in lines(ax, ":") if len(set(line.get_xdata())) == 1]


def test_profiles_draw_the_polynomials_with_the_rest_around_them():
    figure = tr.plot_profiles({"cubic": CUBIC, "quintic": QUINTIC}, rest=0.2, figure=Figure())
    position, velocity, acceleration, jerk = figure.axes
    assert [ax.get_title() for ax in figure.axes] == [
        "position",
        "velocity",
        "acceleration",
        "jerk",
    ]
    for index, polynomial in enumerate((CUBIC, QUINTIC)):
        t, q = position.lines[index].get_data()
        assert t[0] == pytest.approx(-0.2) and t[-1] == pytest.approx(2.2)  # held at rest
        moving = (t >= 0) & (t <= 2)
        assert np.allclose(q[moving], polynomial.position(t[moving])[:, 0])
        t, v = velocity.lines[index].get_data()
        assert np.allclose(v[moving], polynomial.velocity(t[moving])[:, 0])
        assert np.all(v[~moving] == 0)
    # the cubic's acceleration steps from 0 at rest to 6 D / T² = 1.5 at t = 0
    t, a = acceleration.lines[0].get_data()
    at_start = np.flatnonzero(t == 0)
    assert list(a[at_start]) == [0.0, pytest.approx(1.5)]
    # so its jerk is unbounded at both ends; the quintic's acceleration starts at 0: none
    impulses = _impulses(jerk)
    assert sorted(line.get_xdata()[0] for line in impulses) == [0.0, 2.0]
    assert {line.get_color() for line in impulses} == {"C0"}
    (quintic,) = [line for line in jerk.lines if line.get_label() == "quintic"]
    t, j = quintic.get_data()
    inside = np.isfinite(t) & (t > 0) & (t < 2)  # the rest ends at t = 0 with jerk 0
    assert np.allclose(j[inside], QUINTIC.jerk(t[inside])[:, 0])
    assert np.isnan(t).sum() == 3  # the jerk breaks between rest, motion and rest


def test_profiles_mark_the_via_points_and_the_jumps_between_cubics():
    points, times = (
        np.array([[0.0, 1.0], [0.5, 0.2], [1.5, 0.4], [0.2, 1.0]]),
        np.array([0.0, 1.0, 2.0, 3.5]),
    )
    via = reference.via_point_trajectory(points, times)
    figure = tr.plot_profiles({"via": via}, joint=1, rest=0.0, figure=Figure())
    position, _, _, jerk = figure.axes
    (marks,) = [line for line in position.lines if line.get_marker() == "o"]
    assert np.allclose(marks.get_xdata(), times) and np.allclose(marks.get_ydata(), points[:, 1])
    assert position.lines[0].get_xdata()[0] == 0.0  # rest=0: no rest drawn
    # the accelerations of neighbouring cubics differ at every interior knot here
    left = [via.segments[k].acceleration(via.segments[k].duration)[1] for k in range(2)]
    right = [via.segments[k + 1].acceleration(0.0)[1] for k in range(2)]
    assert np.all(np.abs(np.subtract(left, right)) > 0.1)
    assert sorted(line.get_xdata()[0] for line in _impulses(jerk)) == [1.0, 2.0]


def test_profiles_do_not_hold_an_end_that_moves():
    moving = Polynomial(reference.cubic_coefficients([0.0], [1.0], [0.5], [0.0], 1.0), 1.0)
    figure = tr.plot_profiles({"moving start": moving}, figure=Figure())
    t = figure.axes[0].lines[0].get_xdata()
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.1)  # held after the end only
    with pytest.raises(
        ValueError, match=r"^joint \(an index\) must be a whole number in \[0, 0\], got 1$"
    ):
        tr.plot_profiles({"x": moving}, joint=1, figure=Figure())
    with pytest.raises(ValueError, match="at least one"):
        tr.plot_profiles({}, figure=Figure())


ARM_V = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
ARM_A = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])


def _rest_to_rest(q0, qf, duration: float) -> Polynomial:
    zero = np.zeros(len(q0))
    coefficients = reference.quintic_coefficients(q0, qf, zero, zero, zero, zero, duration)
    return Polynomial(coefficients, duration)


def test_limit_ratios_are_the_exact_peaks():
    q0, qf = np.zeros(7), np.array([1.0, 0.1, -0.5, 0.2, 0.0, 0.3, 0.05])
    duration = 1.3
    ratios = tr.limit_ratios(_rest_to_rest(q0, qf, duration), ARM_V, ARM_A)
    distance = np.abs(qf - q0)
    # the quintic's peaks: 15/8 D/T (velocity) and 10√3/3 D/T² (acceleration)
    assert np.allclose(ratios.velocity, 15 / 8 * distance / duration / ARM_V, rtol=1e-12)
    assert np.allclose(
        ratios.acceleration, 10 * np.sqrt(3) / 3 * distance / duration**2 / ARM_A, rtol=1e-12
    )
    # at the minimum duration the binding joint is exactly at its limit; 1 % less breaks it
    shortest = reference.minimum_duration(q0, qf, ARM_V, ARM_A)
    joint, which, ratio = tr.limit_ratios(_rest_to_rest(q0, qf, shortest), ARM_V, ARM_A).binding
    assert (joint, which) == (0, "velocity") and ratio == pytest.approx(1.0, abs=1e-12)
    shorter = tr.limit_ratios(_rest_to_rest(q0, qf, 0.99 * shortest), ARM_V, ARM_A)
    assert not shorter.within and shorter.binding[2] == pytest.approx(1 / 0.99)
    with pytest.raises(ValueError, match="7 positive numbers"):
        tr.limit_ratios(_rest_to_rest(q0, qf, 1.0), ARM_V[:3], ARM_A)


def test_time_scaling_shows_every_joint_against_its_limits():
    q0, qf = np.zeros(7), np.array([0.05, 0.1, 0.05, 0.05, 0.05, 0.05, 0.05])  # a short move
    shortest = reference.minimum_duration(q0, qf, ARM_V, ARM_A)
    trajectory = _rest_to_rest(q0, qf, shortest)
    figure = tr.plot_time_scaling(trajectory, ARM_V, ARM_A, samples=101, figure=Figure())
    left, right = figure.axes
    assert len(left.lines) == len(right.lines) == 8  # seven joints and the limit
    t, ratio = right.lines[3].get_data()
    assert np.allclose(ratio, np.abs(trajectory.acceleration(t)[:, 3]) / ARM_A[3])
    t, ratio = left.lines[6].get_data()
    assert np.allclose(ratio, np.abs(trajectory.velocity(t)[:, 6]) / ARM_V[6])
    assert all(line.get_ydata()[0] == 1.0 for line in lines(left, "--") + lines(right, "--"))
    # D_j / a_j is largest on joint 2 (0.1 / 7.5; T = 0.28 s, velocities need 0.09 s): it binds
    joint, which, _ = tr.limit_ratios(trajectory, ARM_V, ARM_A).binding
    assert (joint, which) == (1, "acceleration")
    title = figure.texts[0].get_text()
    assert "joint 2's acceleration binds (100.0 %)" in title and "within every limit" in title


@functools.cache
def _arm():
    return labkit.load_arm("table")


def test_cartesian_line_figure_remeasures_the_configurations():
    arm = _arm()
    line = reference.cartesian_line(arm, arm.home, arm.fk(arm.home)[0] + [0.1, 0.1, -0.1], 10)
    assert line.complete
    figure = tr.plot_cartesian_line(arm, line, arm.home, tolerance=1e-3, figure=Figure())
    errors, turns, measures = (ax.lines[0] for ax in figure.axes)
    along = 100 * np.linalg.norm(line.targets - line.targets[0], axis=1)
    assert np.allclose(errors.get_xdata(), along)
    gaps = [
        np.linalg.norm(arm.fk(q)[0] - x)
        for q, x in zip(line.configurations, line.targets, strict=False)
    ]
    assert np.allclose(errors.get_ydata(), 1e3 * np.array(gaps))
    assert np.all(errors.get_ydata() <= 1.0) and np.all(turns.get_ydata() <= np.degrees(1e-3))
    assert np.allclose(measures.get_ydata(), [manipulability(arm, q) for q in line.configurations])
    assert "complete" in figure.texts[0].get_text()
    assert errors.get_ydata()[0] == 0.0  # q_start is on its own target


def test_cartesian_line_figure_marks_where_the_line_stopped():
    arm = _arm()
    line = reference.cartesian_line(arm, arm.home, arm.fk(arm.home)[0] + [0.9, 0.0, 0.0], 50)
    assert not line.complete
    figure = tr.plot_cartesian_line(arm, line, figure=Figure())
    reached = len(line.configurations)
    stop = 100 * np.linalg.norm(line.targets[reached] - line.targets[0])
    for ax in figure.axes:
        assert len(ax.lines[0].get_xdata()) == reached
        (marker,) = lines(ax, "--")
        assert np.allclose(marker.get_xdata(), stop)
    assert f"stopped after {reached} of 51 targets" in figure.texts[0].get_text()

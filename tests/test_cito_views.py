"""labkit.cito.views draws the plan it is given: bars where feet push, one line per foot."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from labkit.cito import Plan, SrbModel, views  # noqa: E402


def _plan() -> Plan:
    """Four intervals of 0.1 s: LF pushes in intervals 0 and 2, the others in all of them."""
    model = SrbModel.from_quadruped()
    states = np.tile(model.stand_state(0.52), (5, 1))
    inputs = np.zeros((4, 24))
    inputs[:, [5, 8, 11]] = 150.0
    inputs[[0, 2], 2] = 40.0
    return Plan(0.1, states, inputs)


def test_gait_diagram_bars_are_the_contacts():
    ax = views.gait_diagram(_plan())
    bars = ax.collections
    assert len(bars) == 4
    # LF (the top row) has two bars of 0.1 s, at 0.0 and 0.2 s
    lf = bars[0].get_paths()
    assert len(lf) == 2
    starts = sorted(round(float(p.vertices[:, 0].min()), 6) for p in lf)
    assert starts == [0.0, 0.2]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["RH", "LH", "RF", "LF"]
    plt.close("all")


def test_plan_figure_has_every_panel():
    figure = views.plan_figure(_plan(), title="stand")
    assert len(figure.axes) == 4 and figure._suptitle.get_text() == "stand"
    forces = figure.axes[1]
    assert len(forces.patches) == 4  # one step line per foot
    plt.close("all")
    with pytest.raises(TypeError, match="labkit.cito.Plan"):
        views.gait_diagram(np.zeros((4, 4)))


def test_top_view_draws_footholds_and_obstacles():
    from labkit.cito import navigate

    model = SrbModel.from_quadruped()
    task = navigate(model, duration=0.4, knots=4)
    ax = views.top_view(_plan(), task)
    lines = {line.get_label(): line for line in ax.get_lines()}
    # LF carries 40 N > 5 N in intervals 0 and 2: two footholds; the others four each
    assert len(lines["LF"].get_xdata()) == 2 and len(lines["RH"].get_xdata()) == 4
    assert len(ax.patches) == 2 * len(task.obstacles)  # the cylinder and its clearance
    plt.close("all")
    with pytest.raises(TypeError, match="labkit.cito.Task"):
        views.top_view(_plan(), task="walk")


def test_spline_figure_fits_the_smooth_and_misses_the_jumps():
    """A CoM on a cubic is fit exactly; a force that switches on and off is not, and the
    titles say by how much."""
    model = SrbModel.from_quadruped()
    n = 12
    times = np.linspace(0.0, 1.2, n + 1)
    states = np.tile(model.stand_state(0.52), (n + 1, 1))
    states[:, 0] = 0.3 * times**3 - 0.2 * times  # a cubic: inside every spline space
    inputs = np.zeros((n, 24))
    inputs[:, [5, 8, 11]] = 150.0
    inputs[::3, 2] = 200.0  # LF pushes in every third interval only
    figure = views.spline_figure(Plan(0.1, states, inputs), pieces=4)
    left, right = figure.axes
    assert left.get_title().endswith("worst 0 mm")
    worst = float(right.get_title().split("worst ")[1].split(" N")[0])
    assert worst > 50  # measured 153 N on these 200 N pulses
    with pytest.raises(ValueError, match="pieces"):
        views.spline_figure(Plan(0.1, states, inputs), pieces=10)
    with pytest.raises(ValueError, match="foot"):
        views.spline_figure(Plan(0.1, states, inputs), foot=4)
    plt.close("all")

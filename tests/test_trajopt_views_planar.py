# labkit: instructor-only
# (it draws the reference's planar solutions from solutions/)
"""labkit.trajopt.views.planar: the figures and explorer of notebook 03's 2-D optimisation
draw the data they are given."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from _figures import lines  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from labkit.trajopt import Disc, PlanarProblem, offset_disc_problem  # noqa: E402
from labkit.trajopt.views import planar as po  # noqa: E402
from solutions import trajopt as reference  # noqa: E402


def _offset(**kwargs) -> PlanarProblem:
    return offset_disc_problem(**kwargs)


def test_planar_figure_draws_discs_guesses_paths_and_ends():
    problem = PlanarProblem(
        np.array([-2.0, -0.5]),
        np.array([2.0, 0.6]),
        (Disc((-0.6, 0.2), 0.5), Disc((0.7, -0.3), 0.6)),
        safety=0.2,
        knots=20,
    )
    guesses = {"below": problem.detour_guess(-1), "above": problem.detour_guess(1)}
    paths = {k: reference.optimise_planar_path(problem, g) for k, g in guesses.items()}
    ax = po.plot_planar(problem, paths, guesses, figure=Figure()).axes[0]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    assert sorted(round(c.radius, 6) for c in circles) == [0.5, 0.6, 0.7, 0.8]  # r and r + δ
    rings = [c for c in circles if not c.get_fill()]
    assert len(rings) == 2 and all(c.get_linestyle() == "--" for c in rings)
    dashed, solid = lines(ax, "--"), lines(ax, "-")
    assert [line.get_label() for line in dashed] == ["below: guess", "above: guess"]
    assert np.allclose(np.column_stack(dashed[1].get_data()), guesses["above"])
    drawn = {line.get_label().split(":")[0]: line for line in solid}
    assert np.allclose(np.column_stack(drawn["below"].get_data()), paths["below"])
    assert drawn["below"].get_color() == dashed[0].get_color()  # a guess and its path share it
    cost = problem.cost(paths["above"])
    assert f"cost {cost:.3f}" in drawn["above"].get_label()
    ends = [line for line in ax.lines if line.get_label() in ("start", "goal")]
    assert [tuple(np.ravel(line.get_data())) for line in ends] == [(-2.0, -0.5), (2.0, 0.6)]
    with pytest.raises(ValueError, match=r"\(21, 2\) finite points"):
        po.plot_planar(problem, {"short": paths["below"][:-1]}, figure=Figure())


def _cut_lines(ax):
    return [line for line in ax.lines if line.get_color() == "tab:red" and line.get_lw() == 3.0]


def test_planar_figure_flags_segments_that_cut_a_disc():
    coarse = _offset(radius=1.4, safety=0.0, knots=4)
    points = reference.optimise_planar_path(coarse, coarse.detour_guess(-1))
    assert not coarse.violations(points)  # the knots keep out, yet the segments cut in
    ax = po.plot_planar(coarse, {"coarse": points}, figure=Figure()).axes[0]
    cuts = _cut_lines(ax)
    assert len(cuts) == 2 and cuts[0].get_label() == "segment inside a disc"
    fine = _offset(knots=20)
    points = reference.optimise_planar_path(fine, fine.detour_guess(-1))
    ax = po.plot_planar(fine, {"fine": points}, figure=Figure()).axes[0]
    assert not _cut_lines(ax)


def test_solve_planar_keeps_what_the_solver_could_not_solve():
    discs = (Disc((-0.6, 0.2), 0.5), Disc((0.7, -0.3), 0.6), Disc((0.2, 1.1), 0.3))
    # 30 steps of at most 0.17 reach 5.1: the way below (5.04) fits, the way above (5.17) not
    problem = PlanarProblem(
        np.array([-2.0, -0.5]), np.array([2.0, 0.6]), discs, safety=0.2, knots=30, max_step=0.17
    )
    guesses = {"below": problem.detour_guess(-1), "above": problem.detour_guess(1)}
    result = po.solve_planar(reference.optimise_planar_path, problem, guesses)
    assert list(result.paths) == ["below"] and not problem.violations(result.paths["below"])
    assert result.failures == {"above": "IPOPT stopped: Infeasible_Problem_Detected"}
    assert "above: no solution" in str(result) and "below: cost" in str(result)

    def broken(problem, initial):
        raise ValueError("not a solver failure")

    with pytest.raises(ValueError, match="not a solver failure"):
        po.solve_planar(broken, problem, guesses)


def test_planar_setting_and_the_explorer_unattended():
    figure = po.plot_planar_setting(
        offset_disc_problem, reference.optimise_planar_path, 0.8, 0.2, 12, -1, figure=Figure()
    )
    ax = figure.axes[0]
    assert ax.get_title() == "1 disc, δ = 0.2, N = 12"
    assert [line.get_label().split(":")[0] for line in lines(ax, "--")] == ["right"]
    (path,) = [line for line in lines(ax, "-") if line.get_label().startswith("right")]
    assert len(path.get_xdata()) == 13 and np.all(path.get_ydata() <= 1e-9)  # below the disc
    before = set(plt.get_fignums())
    calls = []

    def solve(problem, initial):
        calls.append((problem.knots, problem.safety, problem.discs[0].radius))
        return reference.optimise_planar_path(problem, initial)

    try:
        po.planar_explorer(offset_disc_problem, solve, knots=(3, 30, 7))
        assert calls == [(7, 0.1, 1.0)]  # once, with the start values
        assert len(set(plt.get_fignums()) - before) == 1
    finally:
        for number in set(plt.get_fignums()) - before:
            plt.close(number)
    with pytest.raises(ValueError, match="minimum <= start <= maximum"):
        po.planar_explorer(offset_disc_problem, solve, radius=(0.3, 1.5, 2.0))
    with pytest.raises(ValueError, match=r"side must be \+1 \(left\) or -1"):
        po.planar_explorer(offset_disc_problem, solve, side=0)


def test_the_explorer_under_a_live_front_end_redraws_on_its_controls(monkeypatch):
    widgets = pytest.importorskip("ipywidgets")
    monkeypatch.setattr(po, "live_frontend", lambda: True)
    controls, real = {}, widgets.interact

    def interact(function, **kwargs):
        controls.update(kwargs)
        return real(function, **kwargs)

    monkeypatch.setattr(widgets, "interact", interact)
    before = set(plt.get_fignums())
    seen = []

    def solve(problem, initial):
        seen.append((problem.knots, problem.discs[0].radius, int(np.sign(initial[1:-1, 1].mean()))))
        return reference.optimise_planar_path(problem, initial)

    try:
        po.planar_explorer(offset_disc_problem, solve)
        assert [type(controls[k]).__name__ for k in ("radius", "safety", "knots", "side")] == [
            "FloatSlider",
            "FloatSlider",
            "IntSlider",
            "ToggleButtons",
        ]
        assert (controls["knots"].min, controls["knots"].max, controls["knots"].value) == (
            3,
            60,
            20,
        )
        controls["knots"].value = 5
        controls["side"].value = -1
        assert seen == [(20, 1.0, 1), (5, 1.0, 1), (5, 1.0, -1)]  # drawn at once, then per change
    finally:
        for number in set(plt.get_fignums()) - before:
            plt.close(number)

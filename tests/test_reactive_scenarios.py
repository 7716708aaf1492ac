# labkit: instructor-only
# (it runs the reference controllers and planners of solutions/)
"""labkit.reactive's scenarios, planar loops and the control architecture of notebook 02."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

import labkit
from labkit import reactive
from labkit.planning import Path, PlanningProblem, verify_path
from labkit.reactive import architecture
from labkit.submission import ROOT
from labkit.world2d import Circle, World2D
from solutions import planning
from solutions import potential_fields as pf


# ------------------------------------------------------------------ scenarios
def test_scenario_runs_a_controller_on_its_own_copy_of_the_arm():
    start, goal = (0.5, -0.1, 0.4), (0.5, 0.1, 0.4)
    scene = reactive.Scenario(goal, start=start, measured=("table",), seconds=1.0, name="hop")
    seen = []

    def controller(arm, t, q, qd):
        seen.append(arm)
        x = arm.fk(q)[0]
        return arm.jacobian(q)[:3].T @ (20.0 * (scene.goal - x))

    result = reactive.run_scenario(scene, controller)
    # the controller always got the same arm, and not the simulated one
    assert len({id(a) for a in seen}) == 1 and seen[0] is not result.arm
    assert np.linalg.norm(result.run.ee[0] - start) < 1e-5  # IK of the start
    assert result.reached and result.time_to_goal < 1.0 and not result.stalled
    assert result.min_clearance > 0.1  # measured 126 mm (the hand 0.15 m above the table)
    assert result.run.q.shape == (1001, 7) and np.allclose(result.arm.q, result.run.q[-1])
    line = result.describe()
    assert line.startswith("hop") and "reached: True" in line and "min clearance" in line
    t, gaps = result.clearance_to(["table"])
    assert len(t) == len(gaps) == 201 and gaps.min() == pytest.approx(
        result.min_clearance, abs=2e-3
    )


def test_scenario_torque_mode_and_moving_obstacle():
    path = reactive.SinusoidPath((0.5, 0.35, 0.55), (0.0, 0.1, 0.0), period=1.0)
    scene = reactive.Scenario(
        (0.0, 0.0, 0.0), scene="moving_obstacle", actuation="torque", path=path, seconds=0.5
    )
    assert scene.mode == "torque"
    result = reactive.run_scenario(scene, lambda arm, t, q, qd: arm.gravity_torques(q) - 5 * qd)
    assert np.allclose(result.run.q[0], result.arm.home)  # no start given: home
    assert np.abs(result.run.q[-1] - result.run.q[0]).max() < 2e-3  # gravity compensation holds
    assert np.allclose(result.run.obstacle[250], path.position(0.25))


def test_scenario_checks_its_inputs():
    with pytest.raises(
        ValueError, match=r"^Scenario.goal must have shape \(3,\), got shape \(2,\)$"
    ):
        reactive.Scenario((0.1, 0.2))
    with pytest.raises(ValueError, match="valid scenes: empty, table"):
        reactive.Scenario((0.5, 0.0, 0.4), scene="kitchen")
    with pytest.raises(ValueError, match="valid: position, torque"):
        reactive.Scenario((0.5, 0.0, 0.4), actuation="force")
    with pytest.raises(ValueError, match="seconds must be a positive number"):
        reactive.Scenario((0.5, 0.0, 0.4), seconds=0)
    with pytest.raises(ValueError, match=r"^Scenario.q0 must have shape \(7,\), got shape \(6,\)$"):
        reactive.Scenario((0.5, 0.0, 0.4), q0=np.zeros(6))
    with pytest.raises(ValueError, match="controller must be a function"):
        reactive.run_scenario(reactive.Scenario((0.5, 0.0, 0.4)), None)


# ------------------------------------------------------------------ planar
WORLD = World2D((0, 0), (10, 10), [Circle((4.5, 5.5), 1.2, "disc")], "one disc")
GOAL_2D = np.array([9.0, 6.0])
GAINS_2D = dict(attractive_gain=1.0, threshold=2.0, repulsive_gain=1.0, influence=1.0)


def _field(p):
    return pf.field_2d(WORLD, p, GOAL_2D, **GAINS_2D)


def test_simulate_point_velocity_and_damped_force_reach_the_goal():
    velocity = reactive.simulate_point(_field, [1.0, 5.0])
    assert velocity.shape == (2001, 2) and np.allclose(velocity[0], [1.0, 5.0])
    # one explicit Euler step of ṗ = F
    assert np.allclose(velocity[1], velocity[0] + 0.01 * _field(velocity[0]))
    assert np.linalg.norm(velocity[-1] - GOAL_2D) < 0.01  # measured 4e-6
    damped = reactive.simulate_point(_field, [1.0, 5.0], mode="force", damping=1.5)
    assert np.linalg.norm(damped[-1] - GOAL_2D) < 0.05  # measured 1.6e-3
    assert not WORLD.in_collision_batch(velocity).any()


def test_simulate_point_undamped_keeps_its_energy_and_wrong_sign_grows():
    # no damping: the unit mass still moves at the end of 20 s; -B feeds energy in
    free = reactive.simulate_point(_field, [1.0, 5.0], mode="force", damping=0.0)
    pumped = reactive.simulate_point(_field, [1.0, 5.0], mode="force", damping=-0.3, seconds=8)
    speed = np.linalg.norm(np.diff(free[-100:], axis=0), axis=1).max() / 0.01
    assert speed > 0.5  # measured 3.5 m/s over the last second; the damped run 0.02 m/s
    # measured: it ends 13.3 away, it started 8.1 away
    assert np.linalg.norm(pumped[-1] - GOAL_2D) > np.linalg.norm(pumped[0] - GOAL_2D)
    with pytest.raises(ValueError, match="valid modes: velocity, force"):
        reactive.simulate_point(_field, [1.0, 5.0], mode="torque")
    with pytest.raises(ValueError, match=r"^start must have shape \(2,\), got shape \(3,\)$"):
        reactive.simulate_point(_field, [1.0, 5.0, 0.0])


def test_simulate_unicycle_rolls_without_sliding_to_the_goal():
    run = reactive.simulate_unicycle(
        _field, pf.project_onto_constraints, pf.unicycle_constraint, [1.0, 5.0, -np.pi / 2]
    )
    assert run.states.shape == (1501, 3) and run.residuals.shape == (1500,)
    assert run.residuals.max() < 1e-12  # the projection keeps A(q) q̇ = 0
    # every step moves along the heading it had (no sideways motion)
    step = np.diff(run.positions, axis=0)
    heading = np.stack([np.cos(run.states[:-1, 2]), np.sin(run.states[:-1, 2])], axis=1)
    assert np.abs(step[:, 0] * heading[:, 1] - step[:, 1] * heading[:, 0]).max() < 1e-12
    assert np.linalg.norm(run.positions[-1] - GOAL_2D) < 0.05  # measured 3e-11
    # a projection that does nothing leaves the sideways part: the residual shows it
    bad = reactive.simulate_unicycle(
        _field, lambda A, F: F, pf.unicycle_constraint, [1.0, 5.0, -np.pi / 2], steps=5
    )
    assert bad.residuals.max() > 0.1
    with pytest.raises(ValueError, match=r"^steps must be a whole number >= 1, got 0$"):
        reactive.simulate_unicycle(
            _field, pf.project_onto_constraints, pf.unicycle_constraint, [0, 0, 0], steps=0
        )


# ------------------------------------------------------------ architecture
def test_grown_obstacles_keep_a_margin():
    ball = labkit.Sphere((0.5, 0.0, 0.5), 0.05, name="b")
    box = labkit.Box((0.5, 0.0, 0.5), (0.1, 0.02, 0.1), name="w")
    assert architecture.grown(ball, 0.08).radius == pytest.approx(0.13)
    assert architecture.grown(box, 0.08).size == pytest.approx((0.18, 0.10, 0.18))
    assert architecture.grown(ball, 0.0) == ball
    with pytest.raises(ValueError, match="margin"):
        architecture.grown(ball, -0.1)
    with pytest.raises(TypeError, match="Box, Sphere or Capsule"):
        architecture.grown("ball", 0.1)


def test_random_crossings_are_well_posed_problems():
    rng = np.random.default_rng(5)
    for _ in range(3):
        crossing = reactive.random_crossing(rng)
        assert crossing.names == ["ball_0", "ball_1", "wall"]
        wall = crossing.obstacles[-1]
        assert 0.45 <= wall.pos[2] + wall.size[2] <= 0.59  # its top, above the hand's 0.4 m
        problem = crossing.problem()  # raises if the start or the goal collides
        start, goal = crossing.configurations()
        assert np.allclose(problem.start, start) and np.allclose(problem.goal, goal)
        # the endpoints keep the margin from the real obstacles (spheres: exactly the distance)
        arm = crossing.arm()
        for q in (start, goal):
            assert arm.min_distance(q, obstacles=crossing.names[:2]).distance > architecture.MARGIN
    with pytest.raises(ValueError, match="static and named"):
        reactive.Crossing((labkit.Sphere((0, 0, 1), 0.1),))


def test_the_sweep_crosses_the_middle_of_the_path():
    crossing, path = architecture.NOTEBOOK, architecture.NOTEBOOK_PATH
    sweep = crossing.sweep(path)
    arm = crossing.arm()
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    middle = np.array([np.interp(arc[-1] / 2, arc, c) for c in path.T])
    hand = arm.fk(middle)[0]
    xs = np.array([sweep.position(t)[0] for t in np.linspace(0, 3.5, 200)])
    assert xs.min() < hand[0] < xs.max()  # it passes through the hand's position
    assert np.allclose(sweep.position(0.3)[1:], hand[1:])
    scene = crossing.scenario(path)
    assert scene.acceleration_limits and scene.tolerance == 0.03
    assert np.allclose(scene.path.center, sweep.center)
    assert np.allclose(scene.q0, path[0]) and "moving_obstacle" in [o.name for o in scene.obstacles]
    with pytest.raises(ValueError, match=r"\(N >= 2, 7\)"):
        crossing.sweep(path[:, :3])


def _graded_paths():
    spec = importlib.util.spec_from_file_location(
        "graded_potential_fields", ROOT / "tests" / "graded" / "test_potential_fields.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return [
        ("visible", module.PLANNED_OBSTACLES, module.PLANNED_PATH, module.PLANNED_SWEEP),
        (
            "hidden",
            module.PLANNED_HIDDEN_OBSTACLES,
            module.PLANNED_HIDDEN_PATH,
            module.PLANNED_HIDDEN_SWEEP,
        ),
    ]


def test_the_stored_paths_are_valid_and_match_their_sweeps():
    stored = [("notebook", architecture.NOTEBOOK.obstacles, architecture.NOTEBOOK_PATH, None)]
    for name, obstacles, path, sweep in stored + _graded_paths():
        crossing = reactive.Crossing(obstacles)
        arm = crossing.arm()
        start, goal = crossing.configurations(arm)
        # they begin and end at the inverse kinematics of A and B (rounded to 1e-4 rad)
        assert np.abs(path[0] - start).max() < 1e-4 and np.abs(path[-1] - goal).max() < 1e-4
        problem = PlanningProblem.from_arm(arm, path[0], path[-1])
        assert verify_path(problem, path) == [], name
        # planned in the model grown by the margin: the whole arm keeps nearly that much from
        # the wall and the balls all along (measured 79.6-80.5 mm; planners check at 0.05 rad,
        # so between checks a path may graze the grown obstacles by a few millimetres)
        clearance = min(
            arm.min_distance(q, obstacles=crossing.names, distmax=0.3).distance
            for q in Path(path).resampled(0.005)
        )
        assert clearance > architecture.MARGIN - 0.005, (name, clearance)
        if sweep is not None:  # the graded tests store the sweep Crossing.sweep computes
            expected = crossing.sweep(path)
            assert np.allclose(sweep.center, expected.center, atol=1e-4), name
            assert np.allclose(sweep.amplitude, expected.amplitude) and sweep.period == 3.5


def test_plan_and_planned_waypoints_fall_back_to_the_stored_path(capsys):
    problem = architecture.NOTEBOOK.problem()
    path = reactive.plan(problem, planning.rrt_connect, planning.shortcut, seed=0)
    assert verify_path(problem, path) == []
    raw = reactive.plan(problem, planning.rrt_connect, seed=0)
    assert path.length() <= raw.length() + 1e-9  # the smoother never lengthens it
    waypoints = reactive.planned_waypoints(problem, planning.rrt_connect, planning.shortcut)
    assert np.allclose(waypoints, path.waypoints) and capsys.readouterr().out == ""

    def stub(problem, rng):
        raise NotImplementedError("implement rrt_connect in exercises/planning.py (hint: ...)")

    stored = architecture.NOTEBOOK_PATH
    got = reactive.planned_waypoints(problem, stub, stored=stored)
    assert np.array_equal(got, stored)
    out = capsys.readouterr().out
    assert "not implemented yet: implement rrt_connect" in out and "hint" not in out
    through = np.array([problem.start, problem.goal])  # straight through the wall
    got = reactive.planned_waypoints(problem, lambda p, r: Path(through), stored=stored)
    assert (
        np.array_equal(got, stored)
        and "its path is not valid: segment 0" in capsys.readouterr().out
    )
    with pytest.raises(ValueError, match="no stored path"):
        reactive.planned_waypoints(problem, lambda p, r: None)


def test_path_and_field_beat_each_layer_alone_on_the_notebook_placement():
    """The notebook's claim: the field alone stalls at the wall, the path alone is hit by the
    sweeping ball, path + field reaches B without contact (measured: 451 mm left; -7 mm;
    1.5 s to B and 68-73 mm clearance, depending on the path)."""
    scene = architecture.NOTEBOOK.scenario(architecture.NOTEBOOK_PATH)
    sweep, path = scene.path, architecture.NOTEBOOK_PATH

    def run(**gains):
        return reactive.run_scenario(
            scene,
            lambda arm, t, q, qd: pf.planned_controller(
                arm, q, path, sweep.position(t), sweep.velocity(t), **gains
            ),
        )

    both, blind = run(), run(repulsive_gain=0.0)
    field = reactive.run_scenario(
        scene,
        lambda arm, t, q, qd: pf.moving_obstacle_controller(
            arm, q, scene.goal, sweep.position(t), sweep.velocity(t)
        ),
    )
    assert both.reached and both.min_clearance > 0.04  # measured 72.5 mm
    assert blind.min_clearance < 0  # measured -11 mm: hit by the sweeping ball
    assert blind.run.closest[int(np.argmin(blind.run.clearance))][1] == "moving_obstacle"
    assert not field.reached and field.run.goal_error[-1] > 0.3  # measured 457 mm left
    assert math.isfinite(both.time_to_goal) and both.time_to_goal < 2.5  # measured 1.54 s

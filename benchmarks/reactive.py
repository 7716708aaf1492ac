"""Reactive whole-body control of the Franka: time per controller step, and success over placements.

Part 1 times, on the configurations of a real closed-loop run (table + 4 balls:
12 moving robot geoms × 5 obstacles), per control step:
- ``mj_step``: one bare MuJoCo physics step (the peer every other line is divided by),
- ``closest_points``: labkit's proximity query (distances, witness points, Jacobians),
- ``naive query``: the same from ``FrankaArm.distances`` + ``point_jacobian`` per close pair
  + ``fk`` + ``jacobian`` (what one writes first),
- ``whole_body_controller``: the reference controller of exercise 8,
- ``closed loop``: one step of :func:`labkit.reactive.simulate` (controller + mj_step +
  the grader's clearance measurement),
each in ms of CPU time and as a fraction of the Franka's 1 ms control period.

Part 2 runs the whole-body controller from A to B over random ball placements
(fixed seed) and prints how many runs reached the goal, touched an obstacle,
stalled in a local minimum (end effector slower than 1 cm/s over the last 0.5 s),
crept (slower than 3 cm/s) or were still on their way.

Part 3 is the control architecture of notebook 02 (:mod:`labkit.reactive.architecture`) over
random placements of a wall and two balls between A and B (fixed seed), a ball sweeping across
the planned path: the pure field (``moving_obstacle_controller`` pulled straight at B), the path
alone (``planned_controller`` with ``repulsive_gain=0``) and path + field (``planned_controller``),
each on the same placement and path (the reference RRT-Connect + shortcut in the model grown by
8 cm). It counts the runs within 3 cm of B at the end without contact, those that touched
anything, ended more than 10 cm from B (trapped: the field alone in front of the wall) or got to
B at some moment, the median time to B, the clearance and the planning time.

Usage: python benchmarks/reactive.py [--placements 100] [--seconds 4] [--seed 0]
       [--crossings 40] [--crossing-seconds 4]
"""

import argparse
import os
import time

import mujoco
import numpy as np

import labkit
from labkit import reactive
from labkit.submission import exercise

PERIOD_MS = 1.0
TARGET_MS = 0.2  # issue 4: at most 0.2 ms per whole-body controller step on one core
START, GOAL = np.array([0.45, -0.3, 0.4]), np.array([0.45, 0.3, 0.4])


def per_call_ms(fn, qs, repeat: int = 5) -> float:
    """CPU time per call (best of ``repeat``): on a shared machine wall time counts the others."""
    best = np.inf
    for _ in range(repeat):
        start = time.process_time()
        for q in qs:
            fn(q)
        best = min(best, (time.process_time() - start) / len(qs))
    return best * 1e3


def timing(pf) -> None:
    balls = [
        labkit.Sphere((0.45, 0.0, 0.55), 0.05, name="ball_0"),
        labkit.Sphere((0.2, 0.05, 0.75), 0.05, name="ball_1"),
        labkit.Sphere((0.6, 0.15, 0.45), 0.04, name="ball_2"),
        labkit.Sphere((0.3, -0.25, 0.6), 0.04, name="ball_3"),
    ]
    names = ["table"] + [b.name for b in balls]
    sim, mine = (labkit.load_arm("table", obstacles=balls) for _ in range(2))
    q0 = reactive.inverse_kinematics(sim, START)

    def controller(t, q, qd):
        return pf.whole_body_controller(mine, q, GOAL, names)

    seconds = 2.0
    start = time.process_time()
    run = reactive.simulate(sim, controller, seconds, GOAL, q0=q0, obstacles=names)
    loop = (time.process_time() - start) / round(seconds / sim.model.opt.timestep) * 1e3
    qs = run.q[::4]
    influence = 0.15
    pairs = [len(reactive.closest_points(mine, q, names, influence)) for q in qs]

    def naive(q):
        mine.fk(q)
        mine.jacobian(q)
        for d in mine.distances(
            q, robot_geoms=reactive.robot_link_geoms(mine), obstacles=names, distmax=influence
        ):
            if d.distance < influence:
                mine.point_jacobian(q, d.robot_body, d.robot_point)

    model, data = sim.model, mujoco.MjData(sim.model)
    data.qpos[:] = sim.data.qpos
    rows = {
        "mj_step (peer)": per_call_ms(lambda q: mujoco.mj_step(model, data), qs),
        "closest_points": per_call_ms(
            lambda q: reactive.closest_points(mine, q, names, influence), qs
        ),
        "naive query (distances + point_jacobian)": per_call_ms(naive, qs),
        "whole_body_controller": per_call_ms(lambda q: controller(0.0, q, None), qs),
        "closed loop, per 1 ms step": loop,
    }
    step = rows["mj_step (peer)"]
    print(
        f"Franka, table + 4 balls: {len(reactive.robot_link_geoms(mine))} robot geoms x "
        f"{len(names)} obstacles, Q* = {influence} m; {len(qs)} configurations of a run, "
        f"{np.mean(pairs):.1f} pairs within Q* on average (max {max(pairs)})"
    )
    print(f"{'':44s} {'ms/step':>8s} {'of 1 ms':>8s} {'x mj_step':>10s}")
    for name, ms in rows.items():
        print(f"{name:44s} {ms:8.3f} {ms / PERIOD_MS:8.1%} {ms / step:10.1f}")
    print(
        f"naive / closest_points: {rows['naive query (distances + point_jacobian)'] / rows['closest_points']:.1f}x"
    )
    whole = rows["whole_body_controller"]
    verdict = "within" if whole <= TARGET_MS else "over"
    print(
        f"whole-body step {whole:.3f} ms = {whole / PERIOD_MS:.0%} of the 1 ms period, "
        f"{verdict} the target of {TARGET_MS} ms"
    )


def random_balls(rng: np.random.Generator, q_start, goal, count: int = 3) -> list:
    """Balls between A and B, clear of the start pose and the goal."""
    balls: list[labkit.Sphere] = []
    while len(balls) < count:
        centre = rng.uniform([0.25, -0.25, 0.35], [0.7, 0.25, 0.8])
        radius = float(rng.uniform(0.03, 0.07))
        if np.linalg.norm(centre - goal) < radius + 0.12:
            continue
        ball = labkit.Sphere(centre, radius, name=f"ball_{len(balls)}")
        test = labkit.load_arm("table", obstacles=[*balls, ball])
        names = [b.name for b in (*balls, ball)]
        if test.min_distance(q_start, obstacles=names).distance < 0.08:
            continue
        balls.append(ball)
    return balls


def placements(pf, count: int, seconds: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    arm = labkit.load_arm("table")
    q0 = reactive.inverse_kinematics(arm, START)
    outcomes = {
        "reached": 0,
        "touched an obstacle": 0,
        "stalled (< 1 cm/s)": 0,
        "creeping (< 3 cm/s)": 0,
        "still moving": 0,
    }
    clearances, times, misses = [], [], []
    start = time.perf_counter()
    for _ in range(count):
        balls = random_balls(rng, q0, GOAL)
        names = ["table"] + [b.name for b in balls]
        sim, mine = (labkit.load_arm("table", obstacles=balls) for _ in range(2))

        def controller(t, q, qd, mine=mine, names=names):
            return pf.whole_body_controller(mine, q, GOAL, names)

        run = reactive.simulate(
            sim, controller, seconds, GOAL, q0=q0, obstacles=names, tolerance=0.03
        )
        clearances.append(run.min_clearance)
        if run.min_clearance <= 0:
            outcomes["touched an obstacle"] += 1
        elif run.reached:
            outcomes["reached"] += 1
            times.append(run.time_to_goal)
        elif run.stalled:
            outcomes["stalled (< 1 cm/s)"] += 1
        elif reactive.detect_stall(run.ee, run.dt, speed=0.03):
            outcomes["creeping (< 3 cm/s)"] += 1
        else:
            outcomes["still moving"] += 1
        if not run.reached:
            misses.append(run.goal_error[-1])
    wall = time.perf_counter() - start
    print(
        f"\nwhole_body_controller from {START} to {GOAL}, 3 random balls, {count} placements "
        f"(seed {seed}), {seconds:g} s each, goal tolerance 3 cm:"
    )
    for name, n in outcomes.items():
        print(f"  {name:26s} {n:4d}  ({n / count:.0%})")
    if times:
        print(f"  time to goal: median {np.median(times):.2f} s, max {max(times):.2f} s")
    if misses:
        print(f"  distance left when not reached: median {np.median(misses) * 100:.1f} cm")
    print(
        f"  min clearance: median {np.median(clearances) * 1000:.1f} mm, lowest {min(clearances) * 1000:.1f} mm"
    )
    print(f"  wall time {wall:.1f} s ({wall / (count * seconds):.2f} s per simulated second)")


def crossings(pf, planning, count: int, seconds: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    kinds = ("field alone", "path alone", "path + field")
    tally = {kind: dict(reached=0, touched=0, trapped=0, visited=0) for kind in kinds}
    clearances = {kind: [] for kind in kinds}
    times = {kind: [] for kind in kinds}
    plan_ms, unplanned = [], 0
    start = time.perf_counter()
    for index in range(count):
        crossing = reactive.random_crossing(rng)
        problem = crossing.problem()
        began = time.perf_counter()
        path = reactive.plan(problem, planning.rrt_connect, planning.shortcut, seed=index)
        plan_ms.append((time.perf_counter() - began) * 1e3)
        if path is None:
            unplanned += 1
            continue
        waypoints = path.waypoints
        scene = crossing.scenario(waypoints, seconds=seconds)
        sweep, goal = scene.path, scene.goal

        def field(arm, t, q, qd, sweep=sweep, goal=goal):
            return pf.moving_obstacle_controller(arm, q, goal, sweep.position(t), sweep.velocity(t))

        def blind(arm, t, q, qd, sweep=sweep, waypoints=waypoints):
            return pf.planned_controller(
                arm, q, waypoints, sweep.position(t), sweep.velocity(t), repulsive_gain=0.0
            )

        def both(arm, t, q, qd, sweep=sweep, waypoints=waypoints):
            return pf.planned_controller(arm, q, waypoints, sweep.position(t), sweep.velocity(t))

        for kind, controller in zip(kinds, (field, blind, both), strict=True):
            run = reactive.run_scenario(scene, controller).run
            counts = tally[kind]
            touched = run.min_clearance <= 0
            counts["touched"] += touched
            counts["reached"] += run.reached and not touched
            counts["trapped"] += bool(run.goal_error[-1] > 0.1)
            counts["visited"] += bool(np.isfinite(run.time_to_goal))
            if np.isfinite(run.time_to_goal):
                times[kind].append(run.time_to_goal)
            clearances[kind].append(run.min_clearance)
    wall = time.perf_counter() - start
    planned = count - unplanned
    print(
        f"\narchitecture: {count} random crossings (seed {seed}; a wall and 2 balls between "
        f"{START} and {GOAL}, a ball sweeping across the path), {seconds:g} s each, goal "
        f"tolerance 3 cm; planned {planned}/{count}, planning median {np.median(plan_ms):.0f} ms"
    )
    print(
        f"  {'':14s} {'reached, no contact':>20s} {'touched':>8s} {'> 10 cm from B':>15s} "
        f"{'at B once':>10s} {'time to B':>10s} {'min clearance (median, lowest)':>31s}"
    )
    for kind in kinds:
        n, gaps = tally[kind], np.array(clearances[kind]) * 1000
        arrival = f"{np.median(times[kind]):.2f} s" if times[kind] else "-"
        print(
            f"  {kind:14s} {n['reached']:12d}/{planned:<7d} {n['touched']:8d} "
            f"{n['trapped']:15d} {n['visited']:10d} {arrival:>10s} "
            f"{np.median(gaps):19.1f} mm {gaps.min():7.1f} mm"
        )
    print(f"  wall time {wall:.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=100)
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--crossings", type=int, default=40)
    parser.add_argument("--crossing-seconds", type=float, default=4.0)
    args = parser.parse_args()
    # the reference, or LABKIT_SUBMISSION's implementation
    os.environ.setdefault("LABKIT_SUBMISSION", "solutions")
    pf = exercise("potential_fields")
    timing(pf)
    if args.placements > 0:
        placements(pf, args.placements, args.seconds, args.seed)
    if args.crossings > 0:
        planning = exercise("planning")
        crossings(pf, planning, args.crossings, args.crossing_seconds, args.seed)


if __name__ == "__main__":
    main()

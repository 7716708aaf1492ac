"""Collision checks per second of the Franka in the cluttered table scene.

Peers, measured in the same run on the same random configurations:
- ``raw``: a bare loop over mj_kinematics + mj_collision (the floor for any
  Python checker of this model),
- ``naive``: what one writes first: set qpos, mj_forward, look at ncon.
labkit's single-call API (`in_collision`) and batch API (`in_collision_batch`)
are printed with their ratio to each peer. For reference, a mesh-collision
Panda (MuJoCo Menagerie) measured ~44k checks/s per core on these machines.

The sphere model (labkit.geometry.ArmSphereModel) follows: configurations per
second in batches of 1, 16 and 256 on the same configurations, with the same
ratios; then how it answers against MuJoCo on configurations near obstacles
(MuJoCo distance below 2 cm, where a conservative model is most likely to be
wrong): false free (MuJoCo finds a contact, the spheres do not; target 0) and
false collisions (the price of the spheres' slack); then edges: certified
``edge_free`` against MuJoCo sampled at 0.05 and 0.02 rad (FrankaArm.edge_free),
per edge, and how many edges each calls free that MuJoCo finds colliding when
re-checked at 1000 points.

Each rate is the best of three passes (the machines are shared). Usage:
python benchmarks/collision.py [--n 20000] [--near 10000] [--edges 300]
"""

import argparse
import time

import mujoco
import numpy as np

import labkit
from labkit.geometry import ArmSphereModel, configurations_near_obstacles

#: passes per measurement; the best is kept (the machines are shared: the fastest pass is
#: the one least disturbed by other work)
REPEAT = 3


def rate(fn, qs) -> float:
    best = np.inf
    for _ in range(REPEAT):
        start = time.perf_counter()
        fn(qs)
        best = min(best, time.perf_counter() - start)
    return len(qs) / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="configurations per method")
    parser.add_argument("--near", type=int, default=10000, help="configurations near obstacles")
    parser.add_argument("--edges", type=int, default=300, help="edges near obstacles")
    args = parser.parse_args()

    arm = labkit.load_arm("table_clutter")
    model, data = arm.model, mujoco.MjData(arm.model)
    qs = np.random.default_rng(0).uniform(arm.lower, arm.upper, size=(args.n, 7))

    def raw(qs):
        for q in qs:
            data.qpos[:7] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)

    def naive(qs):
        for q in qs:
            data.qpos[:7] = q
            mujoco.mj_forward(model, data)
            _ = data.ncon > 0

    def single(qs):
        for q in qs:
            arm.in_collision(q)

    spheres = ArmSphereModel.from_arm(arm)

    def batched(size):
        def run(qs):
            for start in range(0, len(qs), size):
                spheres.in_collision_batch(qs[start : start + size])

        return run

    rates = {
        "raw mj_kinematics+mj_collision": rate(raw, qs),
        "naive mj_forward": rate(naive, qs),
        "labkit in_collision (single)": rate(single, qs),
        "labkit in_collision_batch": rate(arm.in_collision_batch, qs),
        "spheres, batch 1": rate(batched(1), qs[: max(1, len(qs) // 10)]),
        "spheres, batch 16": rate(batched(16), qs),
        "spheres, batch 256": rate(batched(256), qs),
    }
    fraction = arm.in_collision_batch(qs).mean()
    print(
        f"Franka, scene table_clutter ({model.ngeom} geoms), {args.n} random configurations, "
        f"{100 * fraction:.0f} % in collision, one core"
    )
    print(f"{'method':34s} {'checks/s':>10s} {'vs raw':>7s} {'vs naive':>8s} {'vs 44k mesh':>11s}")
    for name, value in rates.items():
        print(
            f"{name:34s} {value:10.0f} {value / rates['raw mj_kinematics+mj_collision']:7.2f} "
            f"{value / rates['naive mj_forward']:8.2f} {value / 44e3:11.2f}"
        )
    print(
        f"spheres: {len(spheres.spheres)} (slack <= {1e3 * spheres.spheres.slack.max():.1f} mm), "
        f"{len(spheres.pairs)} self pairs; spheres batch 256 / labkit batch: "
        f"{rates['spheres, batch 256'] / rates['labkit in_collision_batch']:.2f}"
    )
    conservatism(arm, spheres, args.near)
    edges(arm, spheres, args.edges)


def conservatism(arm, spheres, count: int) -> None:
    """False free and false collisions of the sphere model near obstacles."""
    qs = configurations_near_obstacles(arm, count, np.random.default_rng(1))
    truth = arm.in_collision_batch(qs)
    ours = spheres.in_collision_batch(qs)
    false_free = int((truth & ~ours).sum())
    false_collision = (ours & ~truth).sum() / max(1, (~truth).sum())
    print(
        f"\n{count} configurations within 2 cm of an obstacle, {100 * truth.mean():.0f} % "
        f"colliding (MuJoCo): sphere model false free {false_free} (target 0), "
        f"false collision {100 * false_collision:.2f} % of the free ones"
    )


def edges(arm, spheres, count: int) -> None:
    """Certified sphere edges against MuJoCo's sampled edges: time, and edges called free
    that MuJoCo finds colliding at 1000 points."""
    rng = np.random.default_rng(2)
    starts = configurations_near_obstacles(arm, 2 * count, rng, within=0.05)
    starts = starts[~arm.in_collision_batch(starts)][:count]
    goals = np.clip(starts + rng.normal(scale=0.25, size=starts.shape), arm.lower, arm.upper)
    ts = np.linspace(0.0, 1.0, 1000)[:, None]
    truth = np.array(
        [arm.in_collision_batch(a + ts * (b - a)).any() for a, b in zip(starts, goals, strict=True)]
    )
    checks = {
        "spheres edge_free (certified)": lambda a, b: spheres.edge_free(a, b).free,
        "MuJoCo edge_free, 0.05 rad": lambda a, b: arm.edge_free(a, b, 0.05),
        "MuJoCo edge_free, 0.02 rad": lambda a, b: arm.edge_free(a, b, 0.02),
    }
    print(
        f"\n{len(starts)} edges from configurations within 5 cm of an obstacle, "
        f"{100 * truth.mean():.0f} % colliding at 1000 points (MuJoCo)"
    )
    span = np.abs(goals - starts).max(axis=1)
    configurations = {
        "spheres edge_free (certified)": np.mean(
            [spheres.edge_free(a, b).checked for a, b in zip(starts, goals, strict=True)]
        ),
        "MuJoCo edge_free, 0.05 rad": np.mean(np.ceil(span / 0.05) + 1),
        "MuJoCo edge_free, 0.02 rad": np.mean(np.ceil(span / 0.02) + 1),
    }
    print(
        f"{'edge check':32s} {'edges/s':>8s} {'vs 0.05':>7s} {'configs/edge':>12s} "
        f"{'free':>5s} {'wrong free':>10s}"
    )
    results = {}
    for name, check in checks.items():
        best = np.inf
        for _ in range(REPEAT):
            start = time.perf_counter()
            free = np.array([check(a, b) for a, b in zip(starts, goals, strict=True)], dtype=bool)
            best = min(best, time.perf_counter() - start)
        results[name] = (len(starts) / best, free)
    reference = results["MuJoCo edge_free, 0.05 rad"][0]
    for name, (speed, free) in results.items():
        print(
            f"{name:32s} {speed:8.0f} {speed / reference:7.2f} {configurations[name]:12.1f} "
            f"{int(free.sum()):5d} {int((free & truth).sum()):10d}"
        )


if __name__ == "__main__":
    main()

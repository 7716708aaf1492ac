"""Collision checks per second of the Franka in the cluttered table scene.

Peers, measured in the same run on the same random configurations:
- ``raw``: a bare loop over mj_kinematics + mj_collision (the floor for any
  Python checker of this model),
- ``naive``: what one writes first: set qpos, mj_forward, look at ncon.
labkit's single-call API (`in_collision`) and batch API (`in_collision_batch`)
are printed with their ratio to each peer. For reference, a mesh-collision
Panda (MuJoCo Menagerie) measured ~44k checks/s per core on these machines.

Usage: python benchmarks/collision.py [--n 20000]
"""

import argparse
import time

import mujoco
import numpy as np

import labkit


def rate(fn, qs) -> float:
    start = time.perf_counter()
    fn(qs)
    return len(qs) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20000, help="configurations per method")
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

    rates = {
        "raw mj_kinematics+mj_collision": rate(raw, qs),
        "naive mj_forward": rate(naive, qs),
        "labkit in_collision (single)": rate(single, qs),
        "labkit in_collision_batch": rate(arm.in_collision_batch, qs),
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


if __name__ == "__main__":
    main()

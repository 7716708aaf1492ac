"""Evaluation time of the CasADi sphere model's clearances and Jacobians, vs the numpy model.

Peers, measured in the same run on the same random configurations (one core):
- ``numpy clearance``: ``ArmSphereModel.clearance`` (every sphere against every
  obstacle, the nearest kept, and every self pair; no derivatives);
- ``casadi clearance``: the ``SymbolicArm.clearance`` Function (SX), for one
  configuration and mapped over a trajectory of ``--knots`` knots in one call,
  with and without the self pairs; ``casadi jacobian`` the same for
  ``clearance_jacobian`` (rows × 7 per knot: what IPOPT and a CHOMP gradient need).

The table prints microseconds per call and per configuration, and each time as a
ratio to the numpy clearance of the same number of configurations. The numpy
model has no Jacobian: a finite-difference one would cost 8 (forward) or 14
(central) of its clearance calls, printed for comparison.

Usage: python benchmarks/trajopt_geometry.py [--knots 32] [--repeats 200] [--scene table_clutter]
"""

import argparse
import time

import numpy as np

import labkit
from labkit.geometry import ArmSphereModel
from labkit.geometry.symbolic import SymbolicArm


def best_time(fn, repeats: int) -> float:
    """The fastest of ``repeats`` calls (s): the least disturbed by the shared machine."""
    fn()
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--knots", type=int, default=32, help="knots of the trajectory")
    parser.add_argument("--repeats", type=int, default=200, help="timed calls per entry")
    parser.add_argument("--scene", default="table_clutter", help="a Franka scene")
    args = parser.parse_args()

    arm = labkit.load_arm(args.scene)
    model = ArmSphereModel.from_arm(arm)
    start = time.perf_counter()
    env = SymbolicArm(model)
    build_env = time.perf_counter() - start
    start = time.perf_counter()
    full = SymbolicArm(model, self_pairs=True)
    build_full = time.perf_counter() - start
    rng = np.random.default_rng(0)
    qs = rng.uniform(arm.lower, arm.upper, size=(args.knots, 7))
    q, knots = qs[0], np.ascontiguousarray(qs.T)

    numpy_one = best_time(lambda: model.clearance(qs[:1]), args.repeats)
    numpy_many = best_time(lambda: model.clearance(qs), args.repeats)
    entries = [
        ("numpy clearance", "", 1, numpy_one),
        ("numpy clearance", "", args.knots, numpy_many),
    ]
    for label, sym in (("obstacles", env), ("+ self", full)):
        rows = f"{sym.size} rows {label}"
        clearance, jacobian = sym.clearance, sym.clearance_jacobian
        mapped_clearance = sym.mapped("clearance", args.knots)
        mapped_jacobian = sym.mapped("clearance_jacobian", args.knots)
        entries += [
            ("casadi clearance", rows, 1, best_time(lambda c=clearance: c(q), args.repeats)),
            ("casadi jacobian", rows, 1, best_time(lambda j=jacobian: j(q), args.repeats)),
            (
                "casadi clearance, mapped",
                rows,
                args.knots,
                best_time(lambda c=mapped_clearance: c(knots), args.repeats),
            ),
            (
                "casadi jacobian, mapped",
                rows,
                args.knots,
                best_time(lambda j=mapped_jacobian: j(knots), args.repeats),
            ),
        ]

    print(
        f"Franka, scene {args.scene}: {len(model.spheres)} spheres, {len(model.obstacles)} "
        f"obstacles, {len(model.pairs)} self pairs; best of {args.repeats} calls, one core"
    )
    print(
        f"SymbolicArm build: {build_env:.2f} s (obstacle rows), {build_full:.2f} s (with self "
        f"pairs); {env.rows.fixed_pairs.shape[0]} rows no joint moves left out"
    )
    header = f"{'method':26s} {'rows':22s} {'configs':>7s} {'us/call':>10s} {'us/config':>10s}"
    print(f"{header} {'vs numpy':>9s}")
    for name, rows, count, seconds in entries:
        reference = numpy_one if count == 1 else numpy_many
        print(
            f"{name:26s} {rows:22s} {count:7d} {1e6 * seconds:10.1f} "
            f"{1e6 * seconds / count:10.1f} {seconds / reference:9.2f}"
        )
    print(
        f"numpy finite-difference Jacobian (forward, 8 clearances) ~ "
        f"{8e6 * numpy_one:.0f} us for 1, {8e6 * numpy_many:.0f} us for {args.knots}"
    )


if __name__ == "__main__":
    main()

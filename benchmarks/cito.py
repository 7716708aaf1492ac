"""Contact-implicit trajectory optimisation of the single rigid body: the three tasks, timed.

For each task (``labkit.cito``: ``walk`` 1 m in 2 s, N = 20; ``jump``, ``step_up`` onto a
0.1 m block 1 m ahead in 1.2 s, N = 12; ``navigate`` to (1.6 m, 0.2 m, 0.4 rad) past a
cylinder in 3 s, N = 30; ``walk_tracked``, 1 m in 3 s, N = 24, with a force bound per foot
and a lower μ, the walk the 12-joint robot follows; and, asked for by name, ``step_up``, the
same block in 2 s, N = 20),
motion discovery from the stand (``discover``) and refinement warm-started from it
(``refine``, ε = 1e-2, 1e-3, 1e-4), both with the reference solutions' functions
(``solutions/cito.py``: srb_step, contact_invariant_cost, friction_pyramid,
complementarity). Each row: the build time (CasADi graph and IPOPT set-up), the solve
times and IPOPT iterations, what IPOPT says, the residuals ``labkit.cito.check_plan``
recomputes (dynamics, worst other constraint, terminal, max f^N φ), the contact schedule
(feet carrying more than 5 N per interval: a 0 is a flight phase), and what dominates the solve (IPOPT's own timers:
function and derivative evaluations against the rest, MUMPS and IPOPT's steps). Then, on
the full 12-joint quadruped in MuJoCo (``labkit.cito.track`` on ``scene_robot(task)``: the
task's block as a MuJoCo box, its obstacle as a capsule), whether the refined plan is
followed.

Target (issue 15): walk 1 m with discovery + refinement in ≤ 5 s in total on this machine.

Measured (2 shared cores under varying load from other jobs, OMP_NUM_THREADS=1; three runs):
- walk 1 m: build 0.2-0.4 s + discovery 1.95-3.15 s (235 iterations) + build 0.2-0.4 s +
  refinement 0.29-0.46 s (15 + 15 + 13 iterations): 2.7-4.4 s in all, the target met. Max
  f^N φ 4.9 N·m after discovery, 0.015 N·m after refinement. Feet on the ground per
  interval 21122122221122112132: one or two at a time, the diagonal pairs LF+RH and RF+LH
  in the middle (a slow trot), the schedule unchanged by refinement.
- jump: 0.76 s (142 iterations) + 0.45 s; one flight interval (222012201132).
- step up in 2 s: 3.5-4.8 s (346 iterations) + 0.5-0.7 s; no flight.
- navigate: 2.7-5.2 s (206 iterations) + 1.4-3.2 s (34 + 48 + 29); the CoM passes the
  obstacle at y ≈ 0.22 m (its clearance needs ≥ 0.20 m), with a 0.2 s hop at the start.
- What dominates: IPOPT's own work, 91-94 % of a discovery solve (MUMPS factorisations of
  a non-convex KKT system: most iterations need an inertia correction, i.e. a second
  factorisation); all CasADi evaluations together 6-9 % (Hessian ≈ 5 %, Jacobian ≈ 2 %),
  thanks to SX graphs (every operation a scalar node; MX measured 12× slower when the topic was sized).
  Done about it: METIS ordering and no MUMPS scaling (235 iterations at ~10 ms instead of
  272 at 12-14 ms), forces scaled by the weight, exact Hessians, the student's functions
  wrapped once and mapped over the knots, N = 20 at dt = 0.1 s (the prototype: N = 40 at
  0.05 s, 12 s + 3-10 s). Tried without gain: coarse to fine (N = 10, then N = 20 from it:
  1.3 + 1.5 s), the stand carried along the reference as the guess (258 iterations), the
  duals passed on between refinement solves (45 iterations against 43), tol 1e-4 (the same
  235), a monotone barrier (358), ``neg_curv_test_tol`` 1e-10 (621 iterations at 7 ms).
- Tracking (``labkit.cito.track`` as it stood on 2026-12-21): every refined plan fell
  within 0.6-0.9 s, the walk with a CoM RMS error of 16 cm.
- Alone on the 2 cores (2026-12-24, one run): walk 2.17 s in all (discovery 1.56 s),
  walk_tracked 3.34 s (within the 5 s too), jump 1.12 s, step_up 3.29 s, navigate 3.77 s.
  Each tracked on its task's ground (``scene_robot``): walk_tracked reached its final CoM
  within 4.3 cm (CoM RMS 2.7 cm); the 2 s walk fell at 1.87 s, the jump at 0.66 s (CoM
  RMS 40 cm, torques at the limit in 48 % of samples), the 2 s step-up at 1.60 s (76 %),
  the navigation at 0.98 s (its 0.2 s hop at the start, 41 %). On the step-up the first
  front swing, 22 cm forward and 10 cm up in one interval, ends with the foot 13 cm behind
  its reference against the block's side: swings that short are beyond the legs' PD.
- walk_tracked (``tracked_walk``: 1 m in 3 s, N = 24, f_max = 0.4 m g, μ = 0.4; two
  handles on the gait, no schedule): discovery 3.9-5.5 s (304 iterations) + refinement
  0.5-1.2 s (16 + 18 + 15): 5.2-6.4 s with the builds, a little over the 5 s target
  (N = 20: 3.1 s but a thinner tracking margin; N = 30: 8.1 s). Feet loaded per interval
  243332233423223333333344 (three or more in 18 of 24), max f^N 196 N, quasi-static joint
  torques ≤ 67 N·m (the 2 s walk: 209 N·m). Tracked (feet on the contact schedule, the
  base wrench shared by a QP with torque limits): walks the whole 3 s and ends 4.3 cm from
  the planned final CoM (CoM RMS 2.7 cm, max 4.8 cm, orientation max 12°, torque at the
  limit in 16 % of samples); held 1 s longer it ends 8 cm off. Across 17 plans from
  nearby settings (2.5-4 s, N = 20-40, f_max 0.35-0.45 m g, μ 0.4-0.7) 8 were followed
  to the end: what still fails is two diagonal feet carrying the body for 0.3 s or more
  (the body rolls about the support line, which no stance force can stop: the 3 s trot
  at 2.7 s) and torque saturation at the hips. The 2 s walk falls at 1.2-1.4 s.

Usage: python benchmarks/cito.py [--tasks walk walk_tracked jump step_up navigate] [--repeats 1] [--quick]
    [--no-tracking]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # measured: BLAS threads only add noise here

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # `solutions` is not an installed package

import solutions.cito as reference  # noqa: E402
from labkit.cito import (  # noqa: E402
    SrbModel,
    check_plan,
    discover,
    navigate,
    refine,
    scene_robot,
    step_up,
    track,
    walk,
)


def tracked_walk(model: SrbModel, distance=1.0, *, duration=3.0, knots=24):
    """The walk the 12-joint robot follows (notebook 06): 1 m in 3 s at dt = 0.125 s, with two
    handles on the gait, f_max = 0.4 m g per foot (three feet must stay down) and μ = 0.4
    (the tangential forces, and with them the hip torques, bounded)."""
    return walk(model, distance, duration=duration, knots=knots, mu=0.4,
                force_max=0.4 * model.weight)  # fmt: skip


def tasks(model: SrbModel, quick: bool) -> dict:
    if quick:  # the graded tests' sizes
        return {
            "walk": walk(model, 0.3, duration=1.0, knots=10),
            "walk_tracked": tracked_walk(model, 0.3, duration=1.5, knots=12),
            "jump": step_up(model, 0.1, duration=1.0, knots=10),
            "step_up": step_up(model, 0.05, distance=1.0, edge=0.5, duration=1.5, knots=15),
            "navigate": navigate(model, duration=3.0, knots=30),
        }
    return {
        "walk": walk(model, 1.0, duration=2.0, knots=20),
        "walk_tracked": tracked_walk(model),
        # the same block in 1.2 s instead of 2: measured, a flight interval appears (a jump)
        "jump": step_up(model, 0.1, duration=1.2, knots=12),
        "step_up": step_up(model, 0.1),
        "navigate": navigate(model),
    }


def run(name, task, model, repeats: int, tracking: bool) -> dict:
    best = None
    for _ in range(repeats):
        started = time.perf_counter()
        found = discover(
            task, model, reference.srb_step, reference.contact_invariant_cost,
            reference.friction_pyramid,
        )  # fmt: skip
        middle = time.perf_counter()
        refined = refine(
            task, model, found.plan, reference.srb_step, reference.friction_pyramid,
            reference.complementarity,
        )  # fmt: skip
        total = time.perf_counter() - started
        row = {
            "found": found,
            "refined": refined,
            "discovery_wall": middle - started,
            "refinement_wall": total - (middle - started),
            "total": total,
        }
        if best is None or total < best["total"]:
            best = row
    for stage in ("found", "refined"):
        plan = best[stage].plan
        best[f"{stage}_check"] = check_plan(plan, task, model, reference.srb_step)
    if tracking:
        best["tracking"] = track(best["refined"].plan, scene_robot(task))
    return best


def worst_other(check) -> float:
    return max(check.friction, check.force_bounds, check.penetration, check.boxes,
               check.obstacles)  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/cito.py")
    parser.add_argument("--tasks", nargs="*", default=["walk", "walk_tracked", "jump", "navigate"])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="small horizons (the tests')")
    parser.add_argument("--no-tracking", action="store_true")
    args = parser.parse_args(argv)
    model = SrbModel.from_quadruped()
    available = tasks(model, args.quick)
    unknown = set(args.tasks) - set(available)
    if unknown:
        parser.error(f"unknown tasks {sorted(unknown)}; valid: {', '.join(available)}")
    print("functions: solutions/cito.py's srb_step, contact_invariant_cost, friction_pyramid, "
          "complementarity")  # fmt: skip
    print(f"{'task':<12} {'stage':<10} {'build s':>7} {'solve s':>7} {'iters':>10} "
          f"{'status':<16} {'dyn':>8} {'other':>8} {'term':>8} {'max fφ N·m':>10}  schedule")  # fmt: skip
    results = {}
    for name in args.tasks:
        task = available[name]
        row = run(name, task, model, args.repeats, not args.no_tracking)
        results[name] = row
        found, refined = row["found"], row["refined"]
        for stage, solve, check, iters in (
            ("discovery", found, row["found_check"], str(found.iterations)),
            ("refinement", refined.final, row["refined_check"],
             "+".join(str(s.iterations) for s in refined.solves)),
        ):  # fmt: skip
            seconds = solve.seconds if stage == "discovery" else refined.seconds
            print(
                f"{name:<12} {stage:<10} {solve.build_seconds:7.2f} {seconds:7.2f} {iters:>10} "
                f"{solve.status[:16]:<16} {check.dynamics:8.1e} {worst_other(check):8.1e} "
                f"{check.terminal:8.1e} {check.complementarity:10.3g}  {solve.plan.schedule()}"
            )
        print(f"{name:<12} total (discovery + refinement, wall) {row['total']:.2f} s")
    print("\nwhere the discovery solve goes (IPOPT's timers, % of the solve)")
    for name, row in results.items():
        timings = row["found"].timings
        total = max(sum(timings.values()), 1e-12)
        parts = ", ".join(f"{key} {100 * value / total:.1f}" for key, value in timings.items())
        print(f"{name:<12} {parts}")
    if "walk" in results and not args.quick:
        total = results["walk"]["total"]
        verdict = "met" if total <= 5.0 else "not met"
        print(f"\ntarget: walk 1 m, discovery + refinement ≤ 5 s: {total:.2f} s ({verdict})")
    if not args.no_tracking:
        print("\ntracking the refined plans on the 12-joint quadruped, each on its task's ground")
        for name, row in results.items():
            result = row["tracking"]
            print(
                f"{name:<12} {'success' if result.success else 'failure'}: {result.verdict}; "
                f"CoM RMS {100 * result.com_rms:.1f} cm, torque at the limit "
                f"{100 * result.saturation:.0f} % of samples"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

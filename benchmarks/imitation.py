"""The LASA benchmark: DMP, GMR and the stable DS on the 30 handwriting shapes, in one run (issue 13).

Per shape (:func:`labkit.imitation.load_lasa`: 7 demonstrations of 1000 samples, mm and mm/s,
all ending at the origin), with the reference methods of ``solutions/imitation.py`` (or those of
``LABKIT_SUBMISSION``):

- **DMP**: one primitive per demonstration (``dmp_fit``, 30 basis functions), each replayed from
  its own start (``dmp_rollout`` at the demonstration's own step, 2.5–5 ms);
- **GMR**: ``gmm_em`` with 6 components (``rng`` seed 0) on every 10th sample of the 7
  demonstrations of ``(x, ẋ)``; the field is ``gmr(gmm, x, 2)``;
- **stable DS**: that field made to vanish at the target (``vanishing_at``: GMR's velocity
  there subtracted within 5 mm of it) and corrected by ``lyapunov_correction`` with ``P = fit_quadratic_lyapunov``
  (every 10th sample), ``rho0 = 100``, ``kappa0 = 0.05``.

Measured, per method:

- **fit**: CPU time (``time.process_time``, so the other jobs of a shared machine do not count)
  of everything the method learns from the shape: the 7 ``dmp_fit`` calls; ``gmm_em``;
  ``gmm_em`` + ``fit_quadratic_lyapunov``. Target of the issue: under a second per shape.
- **reproduction** of each demonstration from its own start, mean over the 7: the swept error
  area (SEA, mm²) and the DTW distance (mm, a sum over the matched pairs, so it grows with the
  number of samples) between the demonstration and the reproduction, both on **every 5th
  sample** (200 per demonstration) for all three methods so that the columns compare. The fields
  are followed by :func:`labkit.imitation.integrate` (RK4) at 5 × the demonstration's step from
  the start, all 7 demonstrations in one batch (each row's field scaled by its own step, which
  is exactly RK4 at that step); the DMP rollout, at the demonstration's step, is subsampled.
- **vRMSE** (mm/s): for the fields, ``velocity_rmse`` — the field on all 7000 demonstrated
  positions against the demonstrated velocities; for the DMPs, which are not fields of the
  position, the finite differences (``np.gradient``) of each rollout against its demonstration's
  velocities, sample by sample. Both are root mean squares over the 7000 samples.
- **converged**: the fraction of ``--starts`` random starts (uniform in ``shape.bounds(0.2)``,
  seed ``--seed``) that end within 1 mm of the target: the fields after 1000 RK4 steps of 50 ms
  (:func:`labkit.imitation.convergence`); the DMPs, which converge by construction to a fixed
  goal, from the same starts as perturbed starts (start ``j`` runs primitive ``j mod 7``, same
  goal), for 3τ in 1000 steps of 3τ/1000. (At the demonstration's own step, 3000 steps, the end
  moved by 4e-4 mm — one start on Angle: 0.0119 against 0.0115 mm — at three times the cost.)
  Target of the issue: the stable DS from 100 % of the starts on every shape.

Published figures for SEDS on LASA
----------------------------------
The issue asks for the comparison with SEDS (Khansari-Zadeh and Billard, "Learning stable
nonlinear dynamical systems with Gaussian mixture models", IEEE T-RO 27(5):943–957, 2011) on the
same dataset. The papers that report SEDS on LASA with these measures — Lemme, Meirovitch,
Khansari-Zadeh, Flash, Billard and Steil, "Open-source benchmarking for learned reaching motion
generation in robotics", Paladyn 6, 2015 (SEA, vRMSE, DTWD); Figueroa and Billard, "A
physically-consistent Bayesian non-parametric mixture model for dynamical system learning",
CoRL 2018, PMLR 87:927–946 (RMSE, cosine error, DTWD of SEDS and LPV-DS); Saveriano, "An
energy-based approach to ensure the stability of learned dynamical systems", ICRA 2020,
arXiv:2003.11290 (SEDS among the baselines on LASA) — were found only as titles and abstracts in
the sources this benchmark's author could search: **no SEDS number (SEA, DTWD or vRMSE, with its
units) was found, so none is printed or compared here.** Any figure copied in later must state
its units and preprocessing: those papers' DTWD sums over their own sampling and some
normalise the data, so a DTW in mm from 200 samples per demonstration is not directly their
number.

Last measured (full run: 30 shapes, 100 starts, seed 0, reference solutions; 2 shared cores,
263 s wall), mean / median across the 30 shapes:

    method       fit ms        SEA mm²     DTW mm       vRMSE mm/s  converged        at 100 %
    DMP          2.9 / 2.6     26 / 21     61 / 55      1.9 / 1.8   100.0 % / 100 %  30/30
    GMR          42.5 / 38.2   257 / 178   680 / 365    5.8 / 5.6   8.4 % / 0 %      0/30
    stable DS    68.6 / 73.3   403 / 216   1161 / 658   9.1 / 9.0   100.0 % / 100 %  30/30

- Fits: the slowest shape took 108 ms (stable DS): the target of under a second is met.
- GMR alone reaches 1 mm from 8.4 % of the starts: 1589 of the 3000 rollouts stop at a spurious
  equilibrium, 590 still creep at the end, 570 diverge.
- The stable DS converges from every start on all 30 shapes: the target is **met**. Two things
  were needed (both measured): GMR's velocity at the target is not zero (4–9 mm/s on LShape,
  NShape, Sshape, WShape), and near the target the correction keeps only its part along the
  level sets of V, so the motion circled the target 1.0–1.3 mm away; ``vanishing_at`` subtracts
  it within ~5 mm of the target. And V falls at only ρ₀ = 100 mm²/s far away, where the
  farthest starts begin at V ≈ 3000: 25 s left 2–9 % of the starts of Sshape and WShape on
  their way, so the rollouts run 50 s. (Before both: 26/30 shapes, NShape 76 %, WShape 75 %.)
- The quadratic Lyapunov function costs accuracy where the demonstrations climb it: mean SEA
  410 against GMR's 257 mm², worst on Leaf_2 (1648 against 175 mm²), PShape (671 against 107)
  and BendedLine (703 against 121); within 5 % of GMR's on 14 shapes, and lower on 7 (JShape
  152 against 317).
- The DMPs, one per demonstration, reproduce best (SEA 26 mm² mean) and converge from every
  perturbed start, as they must for a fixed goal; they are not one field for all the
  demonstrations, which is what GMR and the stable DS are.

Usage: python benchmarks/imitation.py [--shapes Angle Sine ...] [--starts 100] [--seed 0]
       [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # `solutions` is not an installed package

import labkit  # noqa: E402, F401  (picks the rendering backend before anything imports mujoco)
from labkit.imitation import (  # noqa: E402
    SHAPES,
    LasaShape,
    convergence,
    dtw_distance,
    fit_quadratic_lyapunov,
    integrate,
    load_lasa,
    random_starts,
    swept_error_area,
    vanishing_at,
    velocity_rmse,
)
from labkit.submission import exercise  # noqa: E402

QUICK_SHAPES = ("Angle", "Sine", "Multi_Models_1")
COMPONENTS = 6  # GMR's mixture
LEARN_STRIDE = 10  # GMR and the Lyapunov fit learn from every 10th sample
COMPARE_STRIDE = 5  # SEA and DTW on every 5th sample, for every method
RHO0, KAPPA0 = 100.0, 0.05
VANISHING_WIDTH = 5.0  # mm: GMR's velocity at the target subtracted within a few mm of it
# convergence of the fields: 50 s, within 1 mm. At 25 s the stable DS missed from 2-9 % of the
# starts on Sshape and WShape (measured, shifted field): V falls at ρ₀ = 100 per second there,
# and the farthest starts begin at V ≈ 3000
DT, STEPS, RADIUS = 0.05, 1000, 1.0
DMP_HORIZON = 3.0  # DMPs from random starts run for 3τ ...
DMP_STEPS = 1000  # ... in this many steps
FIT_TARGET_S = 1.0
METHODS = ("DMP", "GMR", "stable DS")


@dataclass(frozen=True)
class Scores:
    """One method on one shape: fit CPU time (s), mean SEA (mm²) and DTW (mm) over the
    demonstrations (NaN where a reproduction turned non-finite), vRMSE (mm/s), the fraction of
    random starts that converged, why the others did not (failure kind → count) and the
    farthest a finite miss ended from the target (mm; NaN when none)."""

    fit_s: float
    sea: float
    dtw: float
    vrmse: float
    converged: float
    failures: dict[str, int]
    worst_miss: float = np.nan


def cpu(fn):
    """(CPU seconds, result) of ``fn()``."""
    start = time.process_time()
    result = fn()
    return time.process_time() - start, result


def failure_kind(reason: str) -> str:
    """The kind of a :meth:`Convergence.failure` message."""
    if reason.startswith("it stopped"):
        return "spurious equilibrium"
    if reason.startswith("it diverged"):
        return "diverged"
    if "NaN" in reason:
        return "NaN"
    return "still on its way"


def reproduction(pairs) -> tuple[float, float]:
    """Mean SEA and DTW over (demonstration, reproduction) pairs of (T, 2) paths, both already
    on every COMPARE_STRIDE-th sample; NaN when a reproduction is not finite."""
    areas, distances = [], []
    for x, y in pairs:
        if not np.isfinite(y).all():
            return np.nan, np.nan
        areas.append(swept_error_area(x, y))
        distances.append(dtw_distance(x, y))
    return float(np.mean(areas)), float(np.mean(distances))


def score_dmp(im, shape: LasaShape, starts: np.ndarray) -> Scores:
    fit_s, dmps = cpu(lambda: [im.dmp_fit(d.t, d.x) for d in shape.demos])
    paths, errors = [], []
    for d, dmp in zip(shape.demos, dmps, strict=True):
        path = im.dmp_rollout(dmp, float(d.t[1] - d.t[0]), len(d.t) - 1)
        paths.append(path)
        errors.append(np.gradient(path, d.t, axis=0) - d.v)
    sea, dtw = reproduction(
        (d.x[::COMPARE_STRIDE], path[::COMPARE_STRIDE])
        for d, path in zip(shape.demos, paths, strict=True)
    )
    errors = np.concatenate(errors)
    vrmse = float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))
    ends = []
    for j, start in enumerate(starts):
        dmp = dmps[j % len(dmps)].moved(start=start)
        ends.append(im.dmp_rollout(dmp, DMP_HORIZON * dmp.tau / DMP_STEPS, DMP_STEPS)[-1])
    distance = np.linalg.norm(np.array(ends) - shape.target, axis=1)
    misses = int(np.sum(~(distance <= RADIUS)))
    missed = distance[~(distance <= RADIUS) & np.isfinite(distance)]
    worst = float(missed.max()) if missed.size else np.nan
    kinds = {"still on its way": misses}
    return Scores(fit_s, sea, dtw, vrmse, 1.0 - misses / len(starts), kinds, worst)


def fit_fields(im, shape: LasaShape):
    """(GMR fit s, stable-DS fit s, the GMR field, the stable field)."""
    learn = shape.every(LEARN_STRIDE)
    data = np.column_stack([learn.positions, learn.velocities])
    gmr_s, fit = cpu(lambda: im.gmm_em(data, COMPONENTS, np.random.default_rng(0)))
    lyapunov_s, P = cpu(
        lambda: fit_quadratic_lyapunov(learn.positions, learn.velocities, shape.target)
    )
    gmm = fit.gmm

    def gmr_field(x):
        return im.gmr(gmm, x, 2)

    base = vanishing_at(gmr_field, shape.target, VANISHING_WIDTH)

    def stable_field(x):
        return im.lyapunov_correction(x, base(x), P, shape.target, RHO0, KAPPA0)

    return gmr_s, gmr_s + lyapunov_s, gmr_field, stable_field


def score_field(field, fit_s: float, shape: LasaShape, starts: np.ndarray) -> Scores:
    demos = shape.demos
    steps = np.array([d.t[COMPARE_STRIDE] - d.t[0] for d in demos])  # s, one per demonstration
    samples = [len(d.x[::COMPARE_STRIDE]) for d in demos]

    def scaled(x):  # row i advances by its own step when integrate takes steps of 1
        return steps[:, None] * field(x)

    rolled = integrate(scaled, np.array([d.start for d in demos]), 1.0, max(samples) - 1)
    # the reproductions come out one row per COMPARE_STRIDE-th sample of their demonstration
    sea, dtw = reproduction(
        (d.x[::COMPARE_STRIDE], path[:n]) for d, path, n in zip(demos, rolled, samples, strict=True)
    )
    with np.errstate(all="ignore"):
        vrmse = velocity_rmse(field, shape.positions, shape.velocities)
    result = convergence(field, starts, shape.target, dt=DT, steps=STEPS, radius=RADIUS)
    kinds = Counter(failure_kind(result.failure(i)) for i in np.flatnonzero(~result.converged))
    missed = result.final_distance[~result.converged & np.isfinite(result.final_distance)]
    worst = float(missed.max()) if missed.size else np.nan
    return Scores(fit_s, sea, dtw, vrmse, result.fraction, dict(kinds), worst)


def run_shape(im, name: str, starts_count: int, seed: int) -> dict[str, Scores]:
    shape = load_lasa(name)
    starts = random_starts(*shape.bounds(0.2), starts_count, np.random.default_rng(seed))
    gmr_s, stable_s, gmr_field, stable_field = fit_fields(im, shape)
    return {
        "DMP": score_dmp(im, shape, starts),
        "GMR": score_field(gmr_field, gmr_s, shape, starts),
        "stable DS": score_field(stable_field, stable_s, shape, starts),
    }


HEADER = (
    f"{'shape':18s} {'method':10s} {'fit ms':>8s} {'SEA mm²':>10s} {'DTW mm':>9s} "
    f"{'vRMSE mm/s':>11s} {'converged':>10s}  failures"
)


def number(value: float, width: int, digits: int = 0) -> str:
    return f"{value:{width}.{digits}f}" if np.isfinite(value) else f"{'n/a':>{width}s}"


def row(label: str, method: str, s: Scores) -> str:
    failures = ", ".join(f"{k} {n}" for k, n in sorted(s.failures.items()) if n)
    if np.isfinite(s.worst_miss):
        failures += f" (farthest end {s.worst_miss:.3g} mm)"
    return (
        f"{label:18s} {method:10s} {number(s.fit_s * 1e3, 8, 1)} {number(s.sea, 10)} "
        f"{number(s.dtw, 9)} {number(s.vrmse, 11, 1)} {s.converged:10.0%}  {failures}"
    )


def summary(results: dict[str, dict[str, Scores]]) -> None:
    print(f"\nsummary over {len(results)} shapes (mean / median across shapes):")
    print(
        f"{'method':10s} {'fit ms':>15s} {'SEA mm²':>15s} {'DTW mm':>15s} {'vRMSE mm/s':>15s} "
        f"{'converged':>15s} {'shapes at 100 %':>16s} {'max fit ms':>11s}"
    )
    for method in METHODS:
        scores = [r[method] for r in results.values()]

        def stat(values, digits=0):
            values = np.asarray(values, dtype=float)
            ok = values[np.isfinite(values)]
            if ok.size == 0:
                return f"{'n/a':>15s}"
            text = f"{ok.mean():.{digits}f} / {np.median(ok):.{digits}f}"
            if ok.size < values.size:
                text += "*"
            return f"{text:>15s}"

        conv = np.array([s.converged for s in scores])
        print(
            f"{method:10s} {stat([s.fit_s * 1e3 for s in scores], 1)} "
            f"{stat([s.sea for s in scores])} {stat([s.dtw for s in scores])} "
            f"{stat([s.vrmse for s in scores], 1)} "
            f"{f'{conv.mean():.1%} / {np.median(conv):.0%}':>15s} "
            f"{f'{int(np.sum(conv == 1.0))}/{len(scores)}':>16s} "
            f"{max(s.fit_s for s in scores) * 1e3:11.1f}"
        )
    if any(not np.isfinite(s.sea) for r in results.values() for s in r.values()):
        print("  * over the shapes whose reproductions stayed finite")
    kinds: Counter = Counter()
    for r in results.values():
        kinds.update(r["GMR"].failures)
    if kinds:
        print(
            "GMR's failures to converge, over all shapes and starts: "
            + ", ".join(f"{k} {n}" for k, n in kinds.most_common())
        )
    stable = [r["stable DS"] for r in results.values()]
    full = sum(s.converged == 1.0 for s in stable)
    slowest = max(max(r[m].fit_s for m in METHODS) for r in results.values())
    print(
        f"target: stable DS from 100 % of starts on every shape: {full}/{len(stable)} shapes "
        f"({'met' if full == len(stable) else 'not met'}); every fit under {FIT_TARGET_S:g} s per "
        f"shape: slowest {slowest * 1e3:.0f} ms ({'met' if slowest < FIT_TARGET_S else 'not met'})"
    )
    print(
        "SEDS (Khansari-Zadeh & Billard 2011) on LASA: no published SEA / DTWD / vRMSE figure was "
        "found in the sources searched (see this file's docstring); not compared numerically."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shapes", nargs="+", choices=SHAPES, metavar="SHAPE", default=None)
    parser.add_argument("--starts", type=int, default=None, help="random starts (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    parser.add_argument(
        "--quick", action="store_true", help=f"{', '.join(QUICK_SHAPES)} and 20 starts"
    )
    args = parser.parse_args()
    shapes = args.shapes or (QUICK_SHAPES if args.quick else SHAPES)
    starts = args.starts if args.starts is not None else (20 if args.quick else 100)
    if starts < 1:
        parser.error(f"--starts must be a positive number of starts, got {starts}")
    # the reference, or LABKIT_SUBMISSION's implementation
    os.environ.setdefault("LABKIT_SUBMISSION", "solutions")
    im = exercise("imitation")
    print(
        f"LASA: {len(shapes)} shapes, {starts} random starts each in bounds(0.2) (seed "
        f"{args.seed}); SEA and DTW on every {COMPARE_STRIDE}th sample, mean over the 7 "
        f"demonstrations; converged = within {RADIUS:g} mm at the end (fields: {STEPS} RK4 steps "
        f"of {DT * 1e3:.0f} ms; DMPs: {DMP_HORIZON:g}τ); fit = CPU time"
    )
    print(HEADER)
    results: dict[str, dict[str, Scores]] = {}
    wall = time.perf_counter()
    for name in shapes:
        results[name] = run_shape(im, name, starts, args.seed)
        for i, method in enumerate(METHODS):
            print(row(name if i == 0 else "", method, results[name][method]), flush=True)
    summary(results)
    print(f"wall time {time.perf_counter() - wall:.0f} s")


if __name__ == "__main__":
    main()

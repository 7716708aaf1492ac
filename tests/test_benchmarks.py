# labkit: instructor-only
# (benchmarks/ is not part of the student bundle)
"""Smoke tests of benchmarks/planning.py, trajopt_geometry.py and trajopt.py: they run and print
their tables (no timing assertions).

OMPL is in the ``bench`` extra, not ``dev``, so where it is missing (CI) the test is skipped.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: each benchmark runs for seconds: the quick tier (pytest -m "not long") skips them
pytestmark = pytest.mark.long


def test_planning_benchmark_runs() -> None:
    pytest.importorskip("ompl")
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "planning.py"),
            "--quick",
            "--pairs",
            "1",
            "--scenes",
            "table_clutter",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "table_clutter: 1 problems" in result.stdout, result.stdout
    assert "planner    solved  t med ms" in result.stdout, result.stdout
    for row in ("labkit", "labkit-mj", "ompl-sph"):
        assert f"time {row}/ompl" in result.stdout, result.stdout


def test_trajopt_geometry_benchmark_runs() -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "trajopt_geometry.py"), "--repeats", "3"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "casadi clearance, mapped" in result.stdout, result.stdout
    assert "numpy clearance" in result.stdout, result.stdout


def test_trajopt_benchmark_runs() -> None:
    """Part 1 and a tiny subset of the Franka part: one scene, the warm start, CHOMP and the
    Drake peer (skipped, with its message, where pydrake is missing)."""
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "trajopt.py"),
            "--repeats",
            "1",
            "--scenes",
            "table_clutter",
            "--starts",
            "warm",
            "--solvers",
            "chomp",
            "drake",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "time per target labkit/dm_control" in result.stdout, result.stdout
    assert "time labkit (Opti)/nlpsol (SX)" in result.stdout, result.stdout
    rows = [line for line in result.stdout.splitlines() if line.startswith("table_clutter")]
    assert any(line.split()[:3] == ["table_clutter", "warm", "chomp"] for line in rows), (
        result.stdout
    )
    assert "valid (grader): chomp " in result.stdout, result.stdout
    assert "obstacle cost" in result.stdout, result.stdout  # where CHOMP's time went
    try:
        import pydrake  # noqa: F401
    except ImportError:
        assert "Drake skipped: " in result.stdout, result.stdout
    else:
        assert any(line.split()[:3] == ["table_clutter", "warm", "drake"] for line in rows), (
            result.stdout
        )
        assert "solve time ours/Drake: median chomp" in result.stdout, result.stdout


def test_imitation_benchmark_runs() -> None:
    """One LASA shape, 10 starts: the per-shape table, the summary and the SEDS line print, and
    the stable DS converges where GMR alone does not (Angle, measured: 10/10 against 0/10)."""
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "imitation.py"),
            "--quick",
            "--shapes",
            "Angle",
            "--starts",
            "10",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    assert "shape              method       fit ms    SEA mm²    DTW mm" in out, out
    table, _, tail = out.partition("summary over 1 shapes")
    assert tail, out
    rows = {line[19:29].strip(): line for line in table.splitlines()[2:] if line.strip()}
    assert set(rows) == {"DMP", "GMR", "stable DS"}, out
    assert rows["stable DS"].split()[-1] == "100%", out
    assert "100%" not in rows["GMR"], out  # GMR alone stalls at spurious equilibria
    assert "target: stable DS from 100 % of starts on every shape: 1/1 shapes (met)" in tail, out
    assert "SEDS (Khansari-Zadeh & Billard 2011)" in tail, out


def test_rl_benchmark_runs() -> None:
    """Two ARS iterations of 4 directions on each task, their evaluations and the speed table
    (the targets are not met in two iterations, and the table says so)."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "rl.py"), "--quick"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    assert "learner: solutions/rl.py's ars_step and normaliser_update" in out, out
    table, _, speed = out.partition("speed, environment steps/s")
    rows = {
        line.split()[0]: line
        for line in table.splitlines()
        if line[:10].strip() in ("cartpole", "franka", "quadruped")
        and "policy" not in line
        and " no " in line
    }
    assert set(rows) == {"cartpole", "franka", "quadruped"}, out
    assert "franka iteration 2: " in out and "% < 2 cm" in out, out
    assert "/2 walk, mean" in out, out
    for task in ("cartpole", "franka", "quadruped"):
        assert any(line.startswith(task) for line in speed.splitlines()), out


def test_cito_benchmark_runs() -> None:
    """The small walk and box jump of the graded tests' size, discovery and refinement, their
    residual columns and the split of the solve (no tracking: that is the notebook's)."""
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "cito.py"),
            "--quick",
            "--no-tracking",
            "--tasks",
            "walk",
            "jump",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    rows = [line.split() for line in out.splitlines() if line.startswith(("walk ", "jump "))]
    stages = {(row[0], row[1]) for row in rows}
    assert {("walk", "discovery"), ("walk", "refinement"), ("jump", "refinement")} <= stages
    for row in rows:
        if row[1] == "refinement":
            assert row[5] == "Solve_Succeeded", out
            assert float(row[9]) < 0.1, out  # max f^N φ (N·m) after refinement; measured 0.015
    assert "where the discovery solve goes" in out and "solver" in out, out

"""labkit.grading.loops: a closed loop run in the student worker and replayed in the grader
gives the run, the feedback and the robot effects of the same loop in process."""

from __future__ import annotations

import importlib.util
import re

import numpy as np
import pytest

import labkit
from labkit import reactive
from labkit.grading import isolation
from labkit.grading.loops import QD, Command, Q, T, at_time, closed_loop

CONTROLLERS = """
import numpy as np

def pull(arm, q, goal, gain, *, spin=0.0):
    arm.set_q(q)  # an answer may move its own robot: the grader's copy must end the same
    return gain * (goal - q) + spin

def damped(arm, q, qd, t, goal, gain, bad_after=None, bad=None):
    if bad_after is not None and t >= bad_after:
        if bad == "raise":
            raise ValueError("no command today")
        return {"nan": np.full(7, np.nan), "short": np.zeros(3), "none": None}[bad]
    return arm.gravity_torques(q) + gain * (goal - q) - 5.0 * qd

def timed(q, offset):
    return np.concatenate([offset, np.zeros(4)]) - 0.1 * q
"""
CHEAT = """
import mujoco
_step = mujoco.mj_step
mujoco.mj_step = lambda model, data: (_step(model, data), _step(model, data))

def pull(arm, q, goal, gain, *, spin=0.0):
    return gain * (goal - q)
"""


def _module(tmp_path, name: str, text: str):
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(f"_loops_{name}_{tmp_path.name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """The controllers in process and in a student worker."""
    tmp_path = tmp_path_factory.mktemp("loops")
    (tmp_path / "isolated").mkdir()
    (tmp_path / "isolated" / "probe.py").write_text(CONTROLLERS)
    session = isolation.Session(str(tmp_path / "isolated"))
    yield _module(tmp_path, "probe", CONTROLLERS), session.module("probe")
    session.close()


def _pull(module) -> tuple[reactive.Run, labkit.FrankaArm]:
    sim, student = labkit.load_arm("empty"), labkit.load_arm("empty")
    goal = sim.home + 0.2
    controller = Command(module.pull, "pull", (7,), (student, Q, goal, 5.0), {"spin": 0.01})
    ee = sim.fk(goal)[0]
    return closed_loop(reactive.simulate, sim, controller, 0.2, ee, obstacles="floor"), student


def test_a_loop_in_the_worker_is_the_loop_in_process(both):
    local, remote = both
    (here, moved_here), (there, moved_there) = _pull(local), _pull(remote)
    assert len(here.t) == 201
    for field in ("t", "q", "ee", "clearance"):  # bit for bit: the grader's run is judged
        assert np.array_equal(getattr(here, field), getattr(there, field)), field
    assert np.array_equal(moved_here.q, moved_there.q)  # what the answers did to their robot
    assert not np.array_equal(moved_there.q, labkit.load_arm("empty").home)


def test_inputs_of_time_and_keywords_reach_the_function(both):
    local, remote = both
    path = reactive.SinusoidPath((0.45, 0.0, 0.45), (0.3, 0.0, 0.0), 0.4)

    def run(module):
        sim = labkit.load_arm("moving_obstacle")
        offset = at_time(path.position)  # a library object's method: it crosses to the worker
        controller = Command(module.timed, "timed", (7,), (Q,), {"offset": offset})
        return closed_loop(reactive.simulate, sim, controller, 0.1, path.center, path=path)

    here, there = run(local), run(remote)
    assert np.array_equal(here.q, there.q) and np.ptp(here.q[:, 0]) > 1e-4  # it moved


def test_the_simulator_must_be_one_the_worker_can_import(both):
    sim = labkit.load_arm("empty")
    controller = Command(both[1].timed, "timed", (7,), (Q,), {"offset": np.zeros(3)})
    with pytest.raises(ValueError, match="a library function"):
        closed_loop(lambda arm, ctl: None, sim, controller)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ("nan", "the result of damped contains NaN"),
        ("short", r"damped must return a \(7,\) array, got shape \(3,\)"),
        ("none", "damped returned None"),
        ("raise", r"your code raised ValueError: no command today \(probe\.py, line \d+\)"),
    ],
)
def test_a_bad_answer_mid_loop_gets_the_feedback_of_one_call(both, bad, message):
    for module in both:
        sim = labkit.load_arm("empty", actuation="torque")
        student = labkit.load_arm("empty", actuation="torque")
        controller = Command(
            module.damped, "damped", (7,), (student, Q, QD, T, sim.home, 50.0, 0.0295, bad)
        )
        with pytest.raises(Exception) as caught:
            closed_loop(
                reactive.simulate,
                sim,
                controller,
                0.1,
                sim.home[:3],
                mode="torque",
                obstacles="floor",
            )
        text = caught.value.feedback() if hasattr(caught.value, "feedback") else str(caught.value)
        if bad == "raise" and module is both[0]:  # in process the error is the student's own
            assert isinstance(caught.value, ValueError)
            continue
        assert re.search(message, text), text
        if bad != "raise":  # the grader's run stopped at that step (an error stops it at once)
            assert sim.data.time == pytest.approx(0.030)


def test_a_simulation_changed_in_the_worker_is_told_and_judged_on_the_graders(tmp_path):
    (tmp_path / "probe.py").write_text(CHEAT)
    session = isolation.Session(str(tmp_path))
    try:
        sim, student = labkit.load_arm("empty"), labkit.load_arm("empty")
        controller = Command(
            session.module("probe").pull, "pull", (7,), (student, Q, sim.home + 0.2, 5.0)
        )
        with pytest.raises(AssertionError, match="at step 1 of the closed loop .* changed the"):
            closed_loop(reactive.simulate, sim, controller, 0.1, sim.home[:3], obstacles="floor")
    finally:
        session.close()


def test_a_loop_needs_one_command():
    with pytest.raises(ValueError, match="exactly one Command"):
        closed_loop(reactive.simulate, labkit.load_arm("empty"), None, 0.1, np.zeros(3))
    with pytest.raises(ValueError, match="shape must be whole numbers"):
        Command(print, "print", (None,))
    assert T.resolve((1.0, 2.0, 3.0)) == 1.0

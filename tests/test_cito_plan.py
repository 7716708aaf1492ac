"""labkit.cito.Plan: shapes, views, validation and the round trips (file and worker boundary)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from labkit.cito import Plan, SrbModel
from labkit.returns import by_value


@pytest.fixture(scope="module")
def plan() -> Plan:
    x = SrbModel.from_quadruped().stand_state()
    states = np.tile(x, (4, 1))
    states[:, 0] = [0.0, 0.1, 0.2, 0.3]
    inputs = np.zeros((3, 24))
    inputs[1, 2] = 200.0  # LF carries 200 N in interval 1
    return Plan(dt=0.05, states=states, inputs=inputs)


def test_views(plan: Plan) -> None:
    assert plan.knots == 3 and plan.duration == pytest.approx(0.15)
    assert np.allclose(plan.times, [0, 0.05, 0.1, 0.15])
    assert plan.feet.shape == (4, 4, 3) and plan.forces.shape == (3, 4, 3)
    assert np.allclose(plan.com[:, 0], [0.0, 0.1, 0.2, 0.3])
    assert plan.contacts().tolist() == [[False] * 4, [True, False, False, False], [False] * 4]
    with pytest.raises(ValueError):
        plan.states[0, 0] = 1.0  # read-only


def test_round_trips(plan: Plan, tmp_path) -> None:
    back = Plan.load(plan.save(tmp_path / "walk"))
    assert np.array_equal(back.states, plan.states) and back.dt == plan.dt
    entry = by_value(plan)
    assert entry is not None and entry.tag == "cito_plan"
    again = entry.from_plain(*entry.to_plain(plan))
    assert np.array_equal(again.inputs, plan.inputs)
    assert np.array_equal(pickle.loads(pickle.dumps(plan)).states, plan.states)


@pytest.mark.parametrize(
    ("states", "inputs", "message"),
    [
        (np.zeros((3, 35)), np.zeros((2, 24)), "states must be"),
        (np.zeros((3, 36)), np.zeros((3, 24)), "inputs must be"),
        (np.full((3, 36), np.nan), np.zeros((2, 24)), "finite"),
    ],
)
def test_bad_plans(states, inputs, message) -> None:
    with pytest.raises(ValueError, match=message):
        Plan(dt=0.05, states=states, inputs=inputs)
    with pytest.raises(ValueError, match="dt"):
        Plan(dt=0.0, states=np.zeros((3, 36)), inputs=np.zeros((2, 24)))

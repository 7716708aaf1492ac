# labkit: instructor-only
"""labkit.grading.reach: what a patch changes, and which tests can see it."""

from __future__ import annotations

import textwrap

from labkit.grading.reach import EVERYTHING, affected, graded_reach, select
from labkit.grading.runner import collect
from labkit.grading.wrong_answers import load, reached_tests

REFERENCE = textwrap.dedent(
    '''
    """A submission."""
    import numpy as np
    from math import pi

    SCALE = 2.0


    def steer(a, b):
        return a + SCALE * (b - a)


    def rrt(a, b):
        return steer(a, b)


    def rrt_star(a, b):
        return rrt(a, b)


    def grid(a):
        return np.zeros(a) * pi
    '''
)


def _with(old: str, new: str) -> str:
    assert old in REFERENCE
    return REFERENCE.replace(old, new)


def test_a_changed_function_reaches_its_callers_and_no_other():
    patched = _with("a + SCALE * (b - a)", "a - SCALE * (b - a)")
    assert affected(REFERENCE, patched) == {"steer", "rrt", "rrt_star"}
    assert affected(REFERENCE, REFERENCE) == set()


def test_a_constant_an_import_or_a_new_helper_counts():
    assert affected(REFERENCE, _with("SCALE = 2.0", "SCALE = 3.0")) == {
        "SCALE",
        "steer",
        "rrt",
        "rrt_star",
    }
    assert affected(REFERENCE, _with("from math import pi", "from math import e as pi")) == {
        "pi",
        "grid",
    }
    helper = (
        _with("return rrt(a, b)", "return _mine(a, b)") + "\n\ndef _mine(a, b):\n    return a\n"
    )
    assert affected(REFERENCE, helper) == {"_mine", "rrt_star"}
    # the same import again (a patch appends its imports) changes nothing
    assert affected(REFERENCE, REFERENCE + "\nimport numpy as np\n") == set()


def test_code_run_at_import_changes_everything():
    assert affected(REFERENCE, REFERENCE + "\nprint('hello')\n") == EVERYTHING


TESTS = textwrap.dedent(
    """
    import labkit
    import pytest
    from labkit.grading.checks import untouched


    @pytest.fixture
    def planning():
        return labkit.exercise("planning")


    CHECKS = {"steer": lambda p: p.steer(0, 1)}
    TABLE = {"steer": lambda p: p.steer(0, 1)}
    TABLE["grid"] = lambda p: p.grid(2)


    def _by_name(planning, name):
        return TABLE[name](planning)


    def _check_tree(planning, function):
        return getattr(planning, function)(0, 1)


    def test_steer(planning):
        assert planning.steer(0, 1) == 2


    def test_steer_in_place(planning):
        untouched(planning, "planning", "steer", 0, 1)


    def test_rrt(planning):
        _check_tree(planning, "rrt")


    def test_star(planning):
        assert CHECKS


    def test_grid(planning):
        planning.grid(3)


    def test_handed_over(planning):
        somewhere_else(planning)


    def test_table_entry(planning):
        _by_name(planning, "grid")
    """
)


def test_a_test_reaches_what_it_names_through_helpers_strings_and_getattr():
    reached = graded_reach(TESTS)
    assert "steer" in reached["test_steer"] and "rrt" not in reached["test_steer"]
    assert "steer" in reached["test_steer_in_place"]  # named by a string
    assert "rrt" in reached["test_rrt"]  # by getattr, the string where the caller gives it
    assert "steer" in reached["test_star"]  # through a module-level dict
    assert reached["test_handed_over"] == EVERYTHING
    # a table only indexed reaches the entries whose key the test holds; used plainly, all
    assert "grid" in reached["test_table_entry"] and "steer" not in reached["test_table_entry"]
    tests = ["test_steer", "test_steer_in_place", "test_rrt", "test_star[a]", "test_grid"]
    changed = affected(REFERENCE, _with("a + SCALE * (b - a)", "a - SCALE * (b - a)"))
    assert select(tests, reached, changed) == tests[:4]
    assert select(tests, reached, frozenset({"grid"})) == ["test_grid"]
    assert select(tests, reached, EVERYTHING) == tests
    assert select(["test_unknown"], reached, frozenset({"grid"})) == ["test_unknown"]


def test_a_steer_fixture_reaches_the_trees_and_not_the_grid_search():
    steer = next(a for a in load("planning") if a.name == "steer_away")
    picked = reached_tests(steer, [t.name for t in collect(["planning"])])
    assert "test_steer" in picked and "test_rrt_finds_valid_paths" in picked
    assert not any(t.startswith("test_grid_search") for t in picked)

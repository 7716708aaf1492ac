"""labkit.validation: one behaviour for every library input check."""

import math

import numpy as np
import pytest

from labkit.validation import frozen, instance, positive


@pytest.mark.parametrize("value", [2, 0.5, np.float32(0.25), np.int64(3), np.array(1.5)])
def test_positive_takes_numbers(value):
    got = positive(value, "gain")
    assert type(got) is float and math.isclose(got, float(value))


@pytest.mark.parametrize(
    "value", [0, -1.0, math.nan, math.inf, True, np.bool_(True), "1", None, [1.0]]
)
def test_positive_refuses_the_rest_and_says_what_was_expected(value):
    with pytest.raises(ValueError, match=r"^dt must be a positive number \(seconds\), got "):
        positive(value, "dt", "seconds")


def test_positive_with_zero_takes_zero_only_there():
    assert positive(0, "noise", zero=True) == 0.0
    with pytest.raises(ValueError, match=r"^noise must be a number >= 0, got -0\.1$"):
        positive(-0.1, "noise", zero=True)


def test_frozen_is_a_read_only_copy():
    source = [[1, 2], [3, 4]]
    array = frozen(source)
    assert array.dtype == float and not array.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        array[0, 0] = 5.0
    assert frozen(np.arange(3), int).dtype == int


def test_instance_names_what_makes_one():
    assert instance(3.0, float, "gain", "a number") == 3.0
    with pytest.raises(ValueError, match=r"^arm must be a float \(labkit.load_arm\(\)\), got str$"):
        instance("panda", float, "arm", "labkit.load_arm()")

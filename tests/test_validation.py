"""labkit.validation: one behaviour for every library input check."""

import math

import numpy as np
import pytest

from labkit.validation import as_array, frozen, instance, positive, whole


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


@pytest.mark.parametrize(
    ("value", "shape", "got"),
    [
        ([1, 2], (2,), (2,)),
        ([[1, 2], [3, 4], [5, 6]], (None, 2), (3, 2)),
        ([1, 2, 3], (..., 3), (3,)),
        (np.zeros((4, 5, 3)), (..., 3), (4, 5, 3)),
        (np.zeros((2, 7)), (None, None), (2, 7)),
    ],
)
def test_as_array_takes_the_shapes_it_names(value, shape, got):
    array = as_array(value, "x", shape)
    assert array.dtype == float and array.shape == got


@pytest.mark.parametrize(
    ("value", "shape", "message"),
    [
        ([1, 2, 3], (2,), r"^p must have shape \(2,\), got shape \(3,\)$"),
        ([[1, 2]], (2,), r"^p must have shape \(2,\), got shape \(1, 2\)$"),
        ([1, 2], (None, 2), r"^p must have shape \(N, 2\), got shape \(2,\)$"),
        (5.0, (..., 3), r"^p must have shape \(\.\.\., 3\), got shape \(\)$"),
        ([1.0, math.nan], (2,), r"^p must be finite, got \[ 1\. nan\]$"),
        ([[1], [2, 3]], (None, 2), r"^p must be numbers of shape \(N, 2\), got "),
    ],
)
def test_as_array_says_what_shape_was_expected(value, shape, message):
    with pytest.raises(ValueError, match=message):
        as_array(value, "p", shape)


def test_as_array_lets_a_nan_through_only_where_asked():
    assert np.isnan(as_array([math.nan, 0, 0], "p", (3,), finite=False)[0])


@pytest.mark.parametrize("value", [3, np.int64(3), np.uint8(3)])
def test_whole_takes_integers(value):
    got = whole(value, "steps")
    assert type(got) is int and got == 3


@pytest.mark.parametrize("value", [0, -2, 2.0, True, np.bool_(True), "3", None])
def test_whole_refuses_the_rest_and_names_the_range(value):
    with pytest.raises(ValueError, match=r"^steps must be a whole number >= 1, got "):
        whole(value, "steps")


def test_whole_with_a_range():
    assert whole(0, "seed", 0) == 0
    with pytest.raises(ValueError, match=r"^row must be a whole number in \[0, 4\], got 5$"):
        whole(5, "row", 0, most=4)

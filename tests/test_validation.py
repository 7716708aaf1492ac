"""labkit.validation: one behaviour for every library input check."""

import math

import numpy as np
import pytest

from labkit.validation import positive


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

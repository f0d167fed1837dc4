"""kfsem_csp.precision: learned floats rounded to 12 significant digits, inclusive bounds with one slack."""

import math

import numpy as np
import pytest

from kfsem_csp.precision import (
    ABSOLUTE_SLACK,
    RELATIVE_SLACK,
    SIGNIFICANT_DIGITS,
    at_least,
    at_most,
    rounded,
    rounded_tree,
    slack,
    within,
)


@pytest.mark.parametrize("value, expected", [
    (0.039999999999999994, 0.04),  # mean - 2 sigma of 0.05, 0.06, 0.07
    (0.1 + 0.2, 0.3),
    (1 / 3, 0.333333333333),
    (123456.7890123456, 123456.789012),
    (-2 / 3, -0.666666666667),
    (1e-20 / 3, 3.33333333333e-21),
    (0.04, 0.04),
])
def test_rounded_keeps_twelve_significant_digits(value, expected):
    assert SIGNIFICANT_DIGITS == 12
    assert rounded(value) == expected


@pytest.mark.parametrize("value", [0.0, -0.0, -1e-300 * 1e-300])
def test_rounded_zero_is_positive_zero(value):
    result = rounded(value)
    assert result == 0.0 and math.copysign(1.0, result) == 1.0


def test_rounded_keeps_what_has_no_digits():
    assert math.isnan(rounded(math.nan))
    assert rounded(math.inf) == math.inf and rounded(-math.inf) == -math.inf
    assert type(rounded(np.float64(0.1) + np.float64(0.2))) is float


def test_rounding_twice_changes_nothing():
    rng = np.random.default_rng(0)
    for value in rng.normal(0, 1e3, 200).tolist():
        once = rounded(value)
        assert rounded(once) == once and float(repr(once)) == once
        assert abs(once - value) <= 5e-12 * abs(value)


def test_rounded_tree_rounds_floats_and_keeps_everything_else():
    tree = {"a": [0.1 + 0.2, 1, True, None, "0.30000000000000004"], "b": {"c": (2 / 3, -0.0)}}
    result = rounded_tree(tree)
    assert result == {"a": [0.3, 1, True, None, "0.30000000000000004"],
                      "b": {"c": [0.666666666667, 0.0]}}  # tuples become JSON lists
    assert type(result["a"][1]) is int and result["a"][2] is True
    assert tree["a"][0] == 0.1 + 0.2  # the input is left alone


def test_the_slack_grows_with_the_bound():
    assert (ABSOLUTE_SLACK, RELATIVE_SLACK) == (1e-9, 1e-9)
    assert slack(0.0) == 1e-9
    assert slack(-1000.0) == pytest.approx(1e-9 + 1e-6)
    assert np.allclose(slack(np.array([0.0, 1.0, -2.0])), [1e-9, 2e-9, 3e-9])


@pytest.mark.parametrize("bound", [0.0, 0.04, -0.3, 1e6])
def test_a_value_on_the_bound_or_within_the_slack_passes_and_beyond_it_fails(bound):
    inside, outside = slack(bound) * 0.5, slack(bound) * 3
    assert at_least(bound, bound) and at_most(bound, bound)
    assert at_least(bound - inside, bound) and not at_least(bound - outside, bound)
    assert at_most(bound + inside, bound) and not at_most(bound + outside, bound)


def test_within_checks_both_ends_elementwise_and_nan_passes_nothing():
    values = np.array([0.01, 0.02, 0.03, 0.04, 0.05, np.nan])
    assert within(values, 0.02, 0.04).tolist() == [False, True, True, True, False, False]
    assert not at_least(np.nan, 0.0) and not at_most(np.nan, 0.0)
    lows, highs = np.array([0.0, 0.5]), np.array([0.1, 0.6])
    assert within(np.array([0.1, 0.1]), lows, highs).tolist() == [True, False]

"""kfsem_csp.learn.attribute_constraints: unary, equality, linear and identity constraints."""

import numpy as np
import pytest

from kfsem_csp import LearningConfig
from kfsem_csp.learn.attribute_constraints import (
    correlation_p_value,
    equality_constraints,
    identity_constraints,
    linear_constraints,
    range_factor,
    tolerance_factor,
    unary_constraints,
)

SCHEMA = {"color": "discrete", "shape": "discrete", "size": "continuous"}


def obs(**groups):
    """obs(c2=(colors, shapes, sizes), ...)"""
    return {g: dict(zip(SCHEMA, columns)) for g, columns in groups.items()}


def unary(observations, **config):
    """The paper's rules (two sigma, absolute w_max) unless ``config`` says otherwise."""
    found = unary_constraints(observations, SCHEMA, LearningConfig.paper(**config))
    return {(c.group, c.attribute): c for c in found}


def test_discrete_value_shared_by_every_demonstration_is_fixed():
    found = unary(obs(c2=(("red", "blue", "red"), ("cube",) * 3, (0.04,) * 3)))
    assert found[("c2", "shape")].value == "cube"
    assert ("c2", "color") not in found


def test_discrete_values_of_different_types_do_not_match():
    found = unary(obs(c2=((1, "1", 1), ("cube",) * 3, (0.04,) * 3)))
    assert ("c2", "color") not in found


def test_missing_value_leaves_the_attribute_unconstrained():
    found = unary(obs(c2=(("red", None, "red"), ("cube",) * 3, (0.04, None, 0.04))))
    assert ("c2", "color") not in found and ("c2", "size") not in found


def test_two_sigma_range_uses_the_sample_std():
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, (0.05, 0.06, 0.07))))
    size = found[("c2", "size")]
    assert (size.low, size.high) == pytest.approx((0.04, 0.08))
    assert size.std == pytest.approx(0.01)


def test_min_max_range_and_the_floor():
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, (0.02, 0.03, 0.04)),
                      c3=(("r",) * 3, ("s",) * 3, (0.3, 0.3, 0.3))), range_rule="min_max")
    assert (found[("c2", "size")].low, found[("c2", "size")].high) == pytest.approx((0.02, 0.04))
    assert (found[("c3", "size")].low, found[("c3", "size")].high) == pytest.approx((0.295, 0.305))


@pytest.mark.parametrize("sizes", [(0.02, 0.03, 0.04), (0.04, 0.05, 0.06), (0.03, 0.035, 0.04),
                                   (0.05, 0.03, 0.04)])
def test_min_max_ends_are_the_observed_floats(sizes):
    # Rebuilt as centre +- half-width, 0.04..0.06 would become 0.04000000000000001..0.06.
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, sizes)), range_rule="min_max")
    size = found[("c2", "size")]
    assert (size.low, size.high) == (min(sizes), max(sizes))


def test_two_sigma_ends_are_mean_minus_and_plus_k_sigma():
    sizes = np.array([0.04, 0.05, 0.07])
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, tuple(sizes))))
    mean, std = sizes.mean(), sizes.std(ddof=1)
    assert (found[("c2", "size")].low, found[("c2", "size")].high) == (mean - 2 * std,
                                                                       mean + 2 * std)


@pytest.mark.parametrize("rule", ["two_sigma", "min_max"])
def test_the_floor_widens_only_a_narrower_range(rule):
    narrow = (0.3, 0.302, 0.301)  # half-width 0.001 (min-max) or ~0.002 (two sigma) < 0.005
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, narrow)), range_rule=rule)
    size = found[("c2", "size")]
    assert size.high - size.low == pytest.approx(2 * 0.005)
    assert size.low < min(narrow) and size.high > max(narrow)
    wide = (0.3, 0.32, 0.31)  # half-width 0.01 (min-max) or 0.02 (two sigma) > 0.005
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, wide)), range_rule=rule)
    size = found[("c2", "size")]
    if rule == "min_max":
        assert (size.low, size.high) == (0.3, 0.32)
    else:
        assert (size.high - size.low) / 2 > 0.005


def test_std_at_or_above_w_max_is_unconstrained():
    found = unary(obs(c2=(("r",) * 3, ("s",) * 3, (0.01, 0.05, 0.09))))
    assert ("c2", "size") not in found


def test_equality_within_demonstrations_merges_into_chains():
    observations = obs(c2=(("r", "g", "b"), ("cube", "ball", "cube"), (0.1, 0.2, 0.3)),
                       c3=(("x", "y", "z"), ("cube", "ball", "cube"), (0.1, 0.2, 0.3)),
                       c4=(("r", "g", "b"), ("cube", "ball", "cube"), (0.3, 0.1, 0.2)),
                       c5=(("r", "g", "b"), ("cone",) * 3, (0.3, 0.1, 0.2)))
    found = equality_constraints(observations, SCHEMA,
                                 unary_constraints(observations, SCHEMA, LearningConfig()),
                                 identities=[], config=LearningConfig())
    pairs = {(c.groups, c.attribute): c.chain for c in found}
    assert pairs == {(("c2", "c4"), "color"): ("c2", "c4", "c5"),
                     (("c4", "c5"), "color"): ("c2", "c4", "c5"),
                     (("c2", "c3"), "shape"): ("c2", "c3", "c4"),
                     (("c3", "c4"), "shape"): ("c2", "c3", "c4")}


def test_fixed_attributes_give_an_equality_the_teacher_can_keep_but_not_the_papers():
    observations = obs(c2=(("r",) * 3, ("cube",) * 3, (0.1,) * 3),
                       c3=(("r",) * 3, ("cube",) * 3, (0.1,) * 3))
    unary_found = unary_constraints(observations, SCHEMA, LearningConfig())
    # both red in every demonstration: the domains imply the equality, which is learned so
    # that dropping both domains as chance still asks for one colour
    found = equality_constraints(observations, SCHEMA, unary_found, [], LearningConfig())
    assert {(c.groups, c.attribute) for c in found} == {(("c2", "c3"), "color"),
                                                        (("c2", "c3"), "shape")}
    paper = LearningConfig.paper()
    assert equality_constraints(observations, SCHEMA,
                                unary_constraints(observations, SCHEMA, paper), [], paper) == []


def test_linear_chain_keeps_consecutive_pairs_only():
    observations = obs(c2=(("a",) * 3, ("s",) * 3, (0.05, 0.06, 0.07)),
                       c3=(("a",) * 3, ("s",) * 3, (0.3, 0.3, 0.3)),
                       c4=(("a",) * 3, ("s",) * 3, (0.04, 0.05, 0.06)),
                       c6=(("a",) * 3, ("s",) * 3, (0.03, 0.04, 0.05)))
    found = linear_constraints(observations, SCHEMA, [], LearningConfig())
    assert [c.groups for c in found] == [("c2", "c4"), ("c4", "c6")]
    first = found[0]
    assert (first.slope, first.intercept) == pytest.approx((1.0, -0.01))
    assert first.correlation == pytest.approx(1.0)
    assert first.tolerance == LearningConfig().linear_tolerance_floor


def test_weak_correlation_and_zero_variance_give_no_relation():
    observations = obs(c2=(("a",) * 4, ("s",) * 4, (0.01, 0.02, 0.03, 0.04)),
                       c3=(("a",) * 4, ("s",) * 4, (0.02, 0.04, 0.04, 0.02)),
                       c4=(("a",) * 4, ("s",) * 4, (0.3, 0.3, 0.3, 0.3)))
    assert linear_constraints(observations, SCHEMA, [], LearningConfig()) == []


@pytest.mark.parametrize("rule", ["tolerance", "sigmas"])
def test_linear_tolerance_grows_with_the_residuals(rule):
    observations = obs(c2=(("a",) * 4, ("s",) * 4, (0.01, 0.02, 0.03, 0.04)),
                       c3=(("a",) * 4, ("s",) * 4, (0.02, 0.045, 0.06, 0.085)))
    config = LearningConfig(linear_tolerance_rule=rule)
    (found,) = linear_constraints(observations, SCHEMA, [], config)
    b, a = np.array([0.01, 0.02, 0.03, 0.04]), np.array([0.02, 0.045, 0.06, 0.085])
    slope, intercept = np.polyfit(b, a, 1)
    residuals = a - slope * b - intercept
    assert np.sqrt(np.mean(residuals ** 2)) > 0.0015  # so the tolerance is above the floor
    assert (found.slope, found.intercept) == pytest.approx((slope, intercept))
    if rule == "sigmas":  # the paper's: 2 x RMS, whatever n
        expected = 2 * np.sqrt(np.mean(residuals ** 2))
    else:  # Howe's k for n = 4 with the line's 2 degrees of freedom taken out, 99 % sure
        k = 1.959964 * np.sqrt(2 * (1 + 1 / 4) / 0.0201007)  # chi2(0.01, 2 dof) = 0.0201007
        expected = k * np.sqrt(np.sum(residuals ** 2) / 2)
    assert found.tolerance == pytest.approx(max(0.003, expected), rel=1e-5)


def test_the_linear_tolerance_narrows_as_demonstrations_are_added():
    rng = np.random.default_rng(7)
    widths = []
    for n in (3, 5, 10, 40):
        b = np.linspace(0.03, 0.07, n)
        a = 2 * b + 0.01 + rng.normal(0, 0.002, n)
        observations = obs(c2=(("a",) * n, ("s",) * n, tuple(b)),
                           c3=(("a",) * n, ("s",) * n, tuple(a)))
        (found,) = linear_constraints(observations, SCHEMA, [], LearningConfig())
        s = np.sqrt(np.sum((a - found.slope * b - found.intercept) ** 2) / (n - 2))
        widths.append(found.tolerance / s)
    assert widths == sorted(widths, reverse=True)  # fewer samples, a wider band per sigma
    # n = 40: 1.96 x sqrt(38 x 1.025 / chi2(0.01, 38 dof) = 20.691), on its way to 1.96
    assert widths[-1] == pytest.approx(2.689, abs=0.002)


def test_three_points_nearly_on_a_line_give_a_line_99_percent_sure():
    """Two fruits of one kind (sizes within 5 mm of each other) in three demonstrations
    whose sizes happen to lie 0.1 mm from a line: at a range's 90 % confidence the line
    would allow its 3 mm floor and refuse two fruits of a kind 4 mm apart; at 99 % it
    allows 22 mm."""
    b, a = (0.0475, 0.055, 0.0625), (0.04755, 0.0549, 0.06255)
    observations = obs(c5=(("f",) * 3, ("s",) * 3, b), c6=(("f",) * 3, ("s",) * 3, a))

    def off_the_line(line, larger, smaller):
        return abs(larger - (line.slope * smaller + line.intercept))

    (line,) = linear_constraints(observations, SCHEMA, [], LearningConfig())
    residuals = np.array(a) - (line.slope * np.array(b) + line.intercept)
    s = np.sqrt(np.sum(residuals ** 2))  # one degree of freedom
    assert line.tolerance == pytest.approx(180.570 * s, rel=1e-4)  # chi2(0.01, 1) = 0.000157
    assert off_the_line(line, 0.059, 0.055) <= line.tolerance
    ninety = LearningConfig(linear_tolerance_confidence=0.9)
    (tight,) = linear_constraints(observations, SCHEMA, [], ninety)
    assert 18.010 * s < tight.tolerance == pytest.approx(0.003)  # the floor
    assert off_the_line(tight, 0.059, 0.055) > tight.tolerance


def test_two_demonstrations_never_correlate():
    observations = obs(c2=(("a",) * 2, ("s",) * 2, (0.01, 0.02)),
                       c3=(("a",) * 2, ("s",) * 2, (0.02, 0.04)))
    assert linear_constraints(observations, SCHEMA, [], LearningConfig()) == []


def test_identity_same_always_distinct_always_or_nothing():
    found = identity_constraints({"c2": ("A", "B", "C"), "c3": ("D", "D", "E"),
                                  "c5": ("D", "D", "E"), "c6": ("A", "D", "F")})
    kinds = {c.groups: c.kind == "same_object" for c in found}
    assert {c.kind for c in found} == {"same_object", "distinct_object"}
    assert kinds == {("c2", "c3"): False, ("c2", "c5"): False, ("c3", "c5"): True}


def test_no_attribute_constraints_between_one_object():
    observations = obs(c3=(("r", "g", "b"), ("s",) * 3, (0.1, 0.2, 0.3)),
                       c5=(("r", "g", "b"), ("s",) * 3, (0.1, 0.2, 0.3)))
    identities = identity_constraints({"c3": ("A", "B", "C"), "c5": ("A", "B", "C")})
    assert equality_constraints(observations, SCHEMA, [], identities, LearningConfig()) == []
    assert linear_constraints(observations, SCHEMA, identities, LearningConfig()) == []


@pytest.mark.parametrize("n, expected", [(3, 6.9723), (8, 3.2677), (1000, 2.0192)])
def test_the_tolerance_factor_is_howes_for_95_percent_at_90_percent_confidence(n, expected):
    assert tolerance_factor(n, 0.95, 0.9) == pytest.approx(expected, abs=1e-4)


def test_the_tolerance_range_widens_with_few_samples_and_keeps_the_floor():
    three = unary(obs(c2=(("r",) * 3, ("s",) * 3, (0.07, 0.075, 0.08))), range_rule="tolerance")
    k = tolerance_factor(3, LearningConfig().range_coverage, LearningConfig().range_confidence)
    assert k == pytest.approx(6.9723, abs=1e-4)  # 95 % of values with 90 % confidence
    assert three[("c2", "size")].low == pytest.approx(0.075 - k * 0.005, abs=1e-6)
    same = unary(obs(c2=(("r",) * 3, ("s",) * 3, (0.04,) * 3)), range_rule="tolerance")
    assert (same[("c2", "size")].low, same[("c2", "size")].high) == pytest.approx((0.035, 0.045))


SEVEN_OF_ONE_SIZE = np.array([0.07] * 7 + [0.06])  # the top of a size ladder, mostly


def test_a_sample_normality_rejects_gets_chebyshevs_factor():
    k = range_factor(SEVEN_OF_ONE_SIZE, LearningConfig())
    # sqrt((1 + 1/8) / 0.05) x the 90 % upper bound of sigma, sqrt(7 / chi2(0.1, 7))
    assert k == pytest.approx(7.4560, abs=1e-4) and k > tolerance_factor(8, 0.95, 0.9)
    ranges = {rule: unary(obs(c2=(("r",) * 8, ("s",) * 8, tuple(SEVEN_OF_ONE_SIZE))),
                          range_rule="tolerance", range_normality_p_value=p)[("c2", "size")]
              for rule, p in (("normal", 0.0), ("tested", 0.05))}
    assert not ranges["normal"].low <= 0.05  # seven 7 cm cubes and a 6 cm one refuse 5 cm
    assert ranges["tested"].low <= 0.05 <= 0.07 <= ranges["tested"].high


@pytest.mark.parametrize("values", [(0.04, 0.04, 0.055),  # three: a near tie, never tested
                                    (0.03, 0.035, 0.04, 0.045, 0.05, 0.055, 0.06, 0.065),
                                    (0.05,) * 5])  # no spread: the floor decides
def test_normal_looking_samples_and_three_values_keep_howes_factor(values):
    array = np.array(values)
    assert range_factor(array, LearningConfig()) == tolerance_factor(array.size, 0.95, 0.9)


@pytest.mark.parametrize("r, n, expected", [(1.0, 3, 0.0), (0.99, 3, 0.0901), (0.65, 3, 0.5496),
                                            (0.9, 8, 0.0023), (0.5, 2, 1.0)])
def test_the_p_value_of_a_correlation_depends_on_the_number_of_samples(r, n, expected):
    assert correlation_p_value(r, n) == pytest.approx(expected, abs=1e-4)


def test_a_tolerance_range_of_values_never_negative_stops_at_zero():
    wide = unary(obs(c2=(("r",) * 3, ("s",) * 3, (0.02, 0.05, 0.08))), range_rule="tolerance",
                 w_max=1.0)
    assert wide[("c2", "size")].low == 0.0 and wide[("c2", "size")].high > 0.08


def test_a_correlation_exactly_at_the_threshold_is_kept():
    """The threshold is inclusive (|r| >= threshold), as the paper's "0.65 or more"."""
    small = (0.03, 0.04, 0.05, 0.06, 0.07)
    large = (0.05, 0.09, 0.06, 0.10, 0.11)
    observations = obs(c2=(("a",) * 5, ("s",) * 5, small), c3=(("a",) * 5, ("s",) * 5, large))
    r = float(np.corrcoef(np.array(small), np.array(large))[0, 1])
    assert 0.65 < r < 0.99
    at = LearningConfig.paper(correlation_threshold=r)
    above = LearningConfig.paper(correlation_threshold=float(np.nextafter(r, 1.0)))
    (line,) = linear_constraints(observations, SCHEMA, [], at)
    assert line.groups == ("c2", "c3")
    assert linear_constraints(observations, SCHEMA, [], above) == []

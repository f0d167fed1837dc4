"""The learning report: support, warnings, and which demonstration to add (learn/report.py)."""

from __future__ import annotations

import copy

import pytest
from test_imperfect_demonstrations import learned, sized, stacking, with_regrasp

from kfsem_csp import LearningConfig, demonstrations_from_dict, learning_report


def test_the_report_says_which_demonstration_would_tell_whether_colour_matters():
    document = copy.deepcopy(stacking())
    for demo in document["demonstrations"]:
        for frame in demo["keyframes"]:
            for obj in frame["objects"]:
                obj["attributes"]["color"] = "blue"
    report = learning_report(learned(document), demonstrations_from_dict(document))
    assert any("had color 'blue'" in s and "show one of another color" in s
               for s in report.suggestions)
    assert report.support and set(report.support.values()) == {3}


def test_a_fumble_is_a_warning_naming_the_demonstration_and_keyframes():
    document = with_regrasp()
    report = learning_report(learned(document), demonstrations_from_dict(document))
    (warning,) = report.warnings
    assert warning.startswith("demonstration 'demo 2', keyframes 3 and 4: A was put down")
    assert any(line.startswith("warning: ") for line in report.lines())


def test_without_the_demonstrations_there_are_no_warnings_but_the_same_suggestions():
    document = with_regrasp()
    model = learned(document)
    assert learning_report(model).warnings == ()
    assert learning_report(model).suggestions == learning_report(
        model, demonstrations_from_dict(document)).suggestions


def test_the_report_says_which_demonstration_would_tell_whether_an_ordering_matters():
    # the cylinder was larger than the cube in all six, by no line: an ordering
    model = learned(sized((0.03, 0.035, 0.04, 0.05, 0.06, 0.045),
                          (0.042, 0.039, 0.05, 0.053, 0.071, 0.06)))
    assert any(s.startswith("c3's size was larger than c2's in every demonstration")
               and s.endswith("show one where it is smaller")
               for s in learning_report(model).suggestions)


def test_the_report_says_which_demonstration_would_tell_whether_a_line_matters():
    model = learned(sized((0.03, 0.05, 0.04), (0.04, 0.06, 0.05)))  # cylinder = cube + 0.01
    assert any(s.startswith("c3's size followed c2's in every demonstration (")
               and s.endswith("show one where it does not")
               for s in learning_report(model).suggestions)


def test_the_report_says_when_an_ordering_was_left_to_chance():
    document = sized((0.03, 0.05, 0.04), (0.09, 0.055, 0.06))  # the cylinder larger, thrice
    (left,) = [s for s in learning_report(learned(document)).suggestions if "chance" in s]
    assert left == ("c3's size was larger than c2's in all 3 demonstrations, which chance does "
                    "one time in 4, so no ordering was learned: if the order matters, show 3 more")
    kept = learned(document, LearningConfig(order_p_value=1.0))  # learned: nothing left out
    assert not [s for s in learning_report(kept).suggestions if "chance" in s]


@pytest.mark.parametrize("large", [(0.3, 0.31, 0.305),  # their ranges order them already
                                   (0.06, 0.06, 0.06)])  # never varied: its range holds it
def test_no_ordering_is_reported_missing_where_none_could_be_learned(large):
    document = sized((0.03, 0.05, 0.04), large)
    assert not [s for s in learning_report(learned(document)).suggestions if "chance" in s]

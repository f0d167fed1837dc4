"""kfsem_csp.io.document_checks: each field check names its place and field, and accepts the edge values."""

import math

import pytest

from kfsem_csp import ModelFileError
from kfsem_csp.io.document_checks import (
    MAX_EXACT_INTEGER,
    SHOWN_CHARACTERS,
    ModelIndex,
    attribute_field,
    check_between_objects,
    check_keys,
    choice_field,
    document,
    evidence_field,
    is_discrete_value,
    list_field,
    number_field,
    numbers_field,
    object_field,
    show,
    text_field,
    whole_field,
)

ADVICE = " See docs/model-schema.md."
PLACE = document("model file 'm.json'", advice=ADVICE.strip()).at("group 'c2'")
HEADER = "model file 'm.json': group 'c2': "


def fails(check, *args, **kwargs) -> str:
    """The problem a check reports, between the place and the closing full stop and advice."""
    with pytest.raises(ModelFileError) as error:
        check(*args, **kwargs)
    message = str(error.value)
    assert message.startswith(HEADER) and message.endswith("." + ADVICE), message
    return message[len(HEADER):-len(ADVICE) - 1]


# --------------------------------------------------------------------------- places and values


def test_a_place_lists_its_parts_and_ends_with_the_advice():
    assert str(document("model file 'm.json'").fail("it is []")) == "model file 'm.json': it is []."
    deeper = PLACE.at("unary 'size'")
    assert str(deeper.fail("x")) == f"{HEADER[:-2]}, unary 'size': x.{ADVICE}"
    assert PLACE.parts == ("group 'c2'",)  # at() makes a new place


@pytest.mark.parametrize("value, shown", [
    (True, "true"), (False, "false"), (None, "null"), ("c2", "'c2'"), (1.5, "1.5"),
    ("a\ud800", "'a\\ud800'"), ([1, 2], "[1, 2]"),
])
def test_show_writes_json_words_and_escapes_lone_surrogates(value, shown):
    assert show(value) == shown
    show(value).encode("utf-8")


def test_show_cuts_long_values_and_survives_unprintable_ones():
    text = show("x" * 1000)
    assert len(text) == SHOWN_CHARACTERS and text.endswith("...")
    assert show("x" * (SHOWN_CHARACTERS - 2)) == repr("x" * (SHOWN_CHARACTERS - 2))  # just fits
    assert show(10 ** 5000) == "a int too large to print"
    cycle: list = []
    cycle.append(cycle)
    assert show(cycle) == "[[...]]"


# --------------------------------------------------------------------------- keys


def test_check_keys_accepts_required_and_optional_keys():
    check_keys({"kind": 1, "order": 2}, PLACE, ["kind", "order"], ["frame"])
    check_keys({"kind": 1, "order": 2, "frame": 3}, PLACE, ["kind", "order"], ["frame"])


def test_check_keys_names_what_is_missing_or_unknown():
    assert fails(check_keys, {"kind": 1}, PLACE, ["kind", "order"]) == "'order' is missing"
    assert fails(check_keys, {}, PLACE, ["kind", "order"]) == "'kind', 'order' are missing"
    assert fails(check_keys, {"kind": 1, "colour": 2}, PLACE, ["kind"], ["frame"]) == (
        "it has the unknown key(s) 'colour'; allowed are 'frame', 'kind'")


# --------------------------------------------------------------------------- containers and text


def test_object_and_list_fields():
    assert object_field({"pose": {}}, "pose", PLACE) == {}
    assert fails(object_field, {"pose": []}, "pose", PLACE) == "'pose' is [], expected a JSON object"
    assert list_field({"values": []}, "values", PLACE) == []
    assert list_field({"q": [0, 0, 0, 1]}, "q", PLACE, length=4) == [0, 0, 0, 1]
    assert fails(list_field, {"values": {}}, "values", PLACE) == "'values' is {}, expected a JSON array"
    assert fails(list_field, {"q": [1, 0]}, "q", PLACE, length=4) == (
        "'q' is [1, 0], expected an array of 4 numbers")
    assert fails(list_field, {"values": []}, "values", PLACE, nonempty=True) == (
        "'values' is [], expected a non-empty array")


def test_text_and_choice_fields():
    assert text_field({"frame": "w"}, "frame", PLACE) == "w"
    for value in ("", 3, None):
        assert fails(text_field, {"frame": value}, "frame", PLACE) == (
            f"'frame' is {show(value)}, expected a non-empty string")
    assert choice_field({"g": "open"}, "g", PLACE, ["open", "closed"]) == "open"
    assert fails(choice_field, {"g": "half"}, "g", PLACE, ["open", "closed"]) == (
        "'g' is 'half', expected one of 'open', 'closed'")
    assert fails(choice_field, {"g": ["open"]}, "g", PLACE, ["open"]) == (
        "'g' is ['open'], expected one of 'open'")


# --------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("value", [0, -0.0, 1e308, -1e308, MAX_EXACT_INTEGER, -MAX_EXACT_INTEGER,
                                   5e-324])
def test_a_number_field_accepts_every_finite_number_up_to_2_53_whole(value):
    assert number_field({"x": value}, "x", PLACE) == value


@pytest.mark.parametrize("value, problem", [
    (True, "a number"), ("1", "a number"), (None, "a number"), ([1], "a number"),
    (MAX_EXACT_INTEGER + 1, "a number; a whole number must be at most 2**53 in size"),
    (math.nan, "a finite number (JSON has no NaN or infinity)"),
    (-math.inf, "a finite number"),
])
def test_a_number_field_refuses_what_is_no_usable_number(value, problem):
    assert fails(number_field, {"x": value}, "x", PLACE).startswith(
        f"'x' is {show(value)}, expected {problem}")


def test_a_number_field_bounds_are_inclusive():
    assert number_field({"x": 0}, "x", PLACE, low=0) == 0
    assert number_field({"x": 180}, "x", PLACE, low=0, high=180) == 180
    assert fails(number_field, {"x": -0.001}, "x", PLACE, low=0) == (
        "'x' is -0.001, expected a number of at least 0")
    assert fails(number_field, {"x": 180.5}, "x", PLACE, high=180) == (
        "'x' is 180.5, expected a number of at most 180")


def test_a_whole_field():
    assert whole_field({"order": 1}, "order", PLACE, low=1) == 1
    for value in (0, 2.0, True, "2"):
        assert fails(whole_field, {"order": value}, "order", PLACE, low=1) == (
            f"'order' is {show(value)}, expected a whole number of at least 1")


def test_a_numbers_field_names_the_item():
    assert numbers_field({"p": [0, 0.5, 1e308]}, "p", PLACE, 3) == [0, 0.5, 1e308]
    assert numbers_field({"s": [0, 0]}, "s", PLACE, 2, low=0) == [0, 0]
    assert fails(numbers_field, {"p": [0, "0", 0]}, "p", PLACE, 3) == (
        "'p[1]' is '0', expected a number")
    assert fails(numbers_field, {"s": [0, -1e-3]}, "s", PLACE, 2, low=0) == (
        "'s[1]' is -0.001, expected a number of at least 0")
    assert fails(numbers_field, {"p": [0, 0]}, "p", PLACE, 3) == (
        "'p' is [0, 0], expected an array of 3 numbers")


@pytest.mark.parametrize("value, discrete", [
    ("", True), ("red", True), (0, True), (-(10 ** 30), True),
    (True, False), (1.0, False), (None, False), (["red"], False),
])
def test_discrete_values_are_strings_or_whole_numbers(value, discrete):
    assert is_discrete_value(value) is discrete


# --------------------------------------------------------------------------- between groups


INDEX = ModelIndex(
    attributes={"color": "discrete", "size": "continuous"},
    nodes={"c1": {"kind": "initial", "order": 1},
           "c2": {"kind": "keyframe", "order": 2, "frame": "object"},
           "c3": {"kind": "keyframe", "order": 3, "frame": "base"},
           "c4": {"kind": "situational", "order": 4}},
    edges=[])


def test_which_groups_select_an_object():
    assert [n for n in INDEX.nodes if INDEX.selects_object(n)] == ["c2", "c4"]
    assert INDEX.order("c4") == 4


def test_an_edge_between_objects_runs_forward_and_is_keyed_by_kind_and_groups():
    edge = {"source": "c2", "target": "c4", "key": "distinct:c2-c4"}
    check_between_objects(edge, PLACE, INDEX, "distinct:c2-c4")
    assert fails(check_between_objects, {**edge, "target": "c3"}, PLACE, INDEX, "x") == (
        "its target 'c3' selects no scene object (it is not a situational or an object-frame "
        "keyframe group)")
    assert fails(check_between_objects, {**edge, "source": "c1"}, PLACE, INDEX, "x").startswith(
        "its source 'c1' selects no scene object")
    assert fails(check_between_objects, {"source": "c4", "target": "c2", "key": "k"}, PLACE, INDEX,
                 "k") == "it runs from 'c4' back to 'c2'; it must run from the earlier group"
    assert fails(check_between_objects, edge, PLACE, INDEX, "different:c2-c4") == (
        "its key must be 'different:c2-c4': a constraint's id names its kind and groups")


def test_an_attribute_field_must_be_declared_with_the_kind():
    assert attribute_field({"attribute": "color"}, PLACE, INDEX, "discrete") == "color"
    assert fails(attribute_field, {"attribute": "size"}, PLACE, INDEX, "discrete") == (
        "'attribute' is 'size', expected a discrete attribute declared in the graph's "
        "'attributes' (['color'])")
    assert fails(attribute_field, {"attribute": 3}, PLACE, INDEX, "continuous").startswith(
        "'attribute' is 3, expected a continuous attribute")
    empty = ModelIndex(attributes={}, nodes={}, edges=[])
    assert fails(attribute_field, {"attribute": "size"}, PLACE, empty, "continuous").endswith(
        "'attributes' (none)")


def test_evidence_is_any_json_object():
    evidence_field({"evidence": {}}, PLACE)
    evidence_field({"evidence": {"values": [1, "a", None]}}, PLACE)
    assert fails(evidence_field, {"evidence": []}, PLACE) == (
        "'evidence' is [], expected a JSON object")

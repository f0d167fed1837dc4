"""Unary domains: a discrete value, a continuous range (model/constraints/domains.py)."""

import dataclasses
import re

import pytest
from builders import cube, cylinder, scene_of
from kind_checks import assert_mask_agrees_with_holds, node, refusal

from kfsem_csp.model.constraints import RangeDomain, ValueDomain, domain_kind
from kfsem_csp.precision import slack

SHAPE = ValueDomain(groups=("c2",), attribute="shape", value="cube", values=("cube", "cube"))
SIZE = RangeDomain(groups=("c2",), attribute="size", low=0.035, high=0.045, mean=0.04,
                   std=0.002, values=(0.038, 0.042))


def three_objects(shape=("cube", "cylinder", "cube"), size=(0.04, 0.03, None)):
    room = scene_of(cube("O1", "red"), cylinder("O2", "red"), cube("O3", "blue", y=0.0))
    return dataclasses.replace(room, attributes={**room.attributes, "shape": shape, "size": size})


@pytest.mark.parametrize("domain, tag", [(SHAPE, "discrete"), (SIZE, "continuous")])
def test_the_id_names_group_and_attribute_and_the_tag_finds_the_kind(domain, tag):
    assert domain.id == f"unary:c2:{domain.attribute}" and domain.group == "c2"
    assert domain.kind == "unary" and domain.tag == tag and domain_kind(tag) is type(domain)
    assert domain.attribute_kind == tag


@pytest.mark.parametrize("domain", [SHAPE, SIZE])
def test_the_json_form_round_trips(domain):
    entry = domain.to_json()
    assert entry["kind"] == domain.tag and "attribute" not in entry  # keyed by attribute
    again = type(domain).from_json(("c2",), {"attribute": domain.attribute, **entry})
    assert again == domain and again.to_json() == entry


def test_the_json_forms_fields():
    assert SHAPE.to_json() == {"kind": "discrete", "values": ["cube", "cube"], "value": "cube"}
    assert SIZE.to_json() == {"kind": "continuous", "values": [0.038, 0.042], "low": 0.035,
                              "high": 0.045, "mean": 0.04, "std": 0.002}


@pytest.mark.parametrize("attribute, field, value, message", [
    ("shape", "value", ["cube"], "'value' is .*expected a string or a whole number"),
    ("shape", "values", [], "'values'"),
    ("shape", "values", ["cube", 0.5], r"'values\[1\]' is 0.5"),
    ("size", "low", "small", "'low' is 'small'"),
    ("size", "std", -1.0, "'std' is -1.*at least 0"),
    ("size", "high", 0.0, "'low' is 0.035 but 'high' is 0.0; a range needs low <= high"),
    ("size", "mean", None, "'mean'"),
])
def test_a_bad_field_is_refused_by_name(stacking, attribute, field, value, message):
    def edit(document):
        node(document, "c2")["unary"][attribute][field] = value

    text = refusal(stacking, edit)
    assert "c2" in text and attribute in text
    assert re.search(message, text), text


def test_an_unknown_key_is_refused(stacking):
    text = refusal(stacking, lambda d: node(d, "c2")["unary"]["shape"].update(colour="red"))
    assert "unknown key(s) 'colour'" in text


def test_sentences_conditions_and_labels():
    assert SHAPE.sentence() == "c2 must have shape 'cube'"
    assert SHAPE.condition() == "shape 'cube'" and SHAPE.domain_text() == "shape = cube"
    assert SIZE.sentence() == "c2 must have size between 0.035 and 0.045"
    assert SIZE.domain_text() == "size in [0.035, 0.045]" and SIZE.label() == SIZE.domain_text()
    assert ValueDomain(groups=("c2",), attribute="mark", value=1).condition() == "mark 1"


def test_the_masks_agree_with_holds_on_every_object(stacking):
    room = three_objects()
    assert assert_mask_agrees_with_holds(stacking, SHAPE, room).tolist() == [True, False, True]
    assert assert_mask_agrees_with_holds(stacking, SIZE, room).tolist() == [True, False, False]


@pytest.mark.parametrize("shape", [("1", 1, True), (1, "cube", None)])
def test_a_discrete_value_matches_only_its_own_type(stacking, shape):
    one = ValueDomain(groups=("c2",), attribute="shape", value=1)
    mask = assert_mask_agrees_with_holds(stacking, one, three_objects(shape=shape))
    assert mask.tolist() == [value == 1 and type(value) is int for value in shape]


@pytest.mark.parametrize("slacks, inside", [(0.0, True), (0.5, True), (1.0, True), (3.0, False)])
@pytest.mark.parametrize("end, direction", [("low", -1), ("high", +1)])
def test_a_range_is_inclusive_with_the_one_slack(stacking, end, direction, slacks, inside):
    bound = getattr(SIZE, end)
    value = float(bound + direction * slacks * slack(bound))
    mask = assert_mask_agrees_with_holds(stacking, SIZE, three_objects(size=(value, 0.04, 0.04)))
    assert mask.tolist() == [inside, True, True]


@pytest.mark.parametrize("size", ["0.04", True, float("nan"), None])
def test_a_size_that_is_not_a_number_is_outside_every_range(stacking, size):
    mask = assert_mask_agrees_with_holds(stacking, SIZE, three_objects(size=(size, 0.04, 0.04)))
    assert mask.tolist() == [False, True, True]


def test_a_domain_is_read_only():
    with pytest.raises(dataclasses.FrozenInstanceError):
        SHAPE.value = "ball"  # type: ignore[misc]
    assert isinstance(SHAPE.values, tuple)

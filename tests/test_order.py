"""An ordering of a continuous attribute between two groups (constraints/order.py)."""

import dataclasses
import re

import pytest
from builders import cube, scene_of
from kind_checks import assert_mask_agrees_with_holds, refusal

from kfsem_csp.model.constraints import OrderRelation, edge_kind
from kfsem_csp.precision import slack
from kfsem_csp.verify.candidate_matrix import NOT_IN_PAPER

LARGER = OrderRelation(groups=("c2", "c3"), attribute="size", larger=True, margin=0.002,
                       evidence={"source": [0.03, 0.05], "target": [0.09, 0.055]})


def sized(*sizes):
    room = scene_of(*(cube(f"O{i}", "red", y=0.1 * i) for i in range(1, len(sizes) + 1)))
    return dataclasses.replace(room, attributes={**room.attributes, "size": tuple(sizes)})


def with_order(model, **fields) -> dict:
    entry = {"source": "c2", "target": "c3", "key": "order:c2-c3:size", **LARGER.to_json(),
             **fields}
    return lambda d: d["edges"].append(entry)


def test_the_id_names_the_groups_and_the_attribute():
    assert LARGER.id == "order:c2-c3:size" and LARGER.kind == LARGER.tag == "order"
    assert edge_kind("order") is OrderRelation and "order" in NOT_IN_PAPER


def test_the_json_form_round_trips():
    entry = LARGER.to_json()
    assert entry == {"kind": "order", "attribute": "size", "larger": True, "margin": 0.002,
                     "evidence": {"source": [0.03, 0.05], "target": [0.09, 0.055]}}
    again = OrderRelation.from_json(("c2", "c3"), entry)
    assert again == LARGER and again.to_json() == entry


@pytest.mark.parametrize("field, value, message", [
    ("larger", 1, "'larger' is 1, expected true or false"),
    ("margin", -0.001, "'margin' is -0.001.*at least 0"),
    ("attribute", "color", "'attribute' is 'color'"),  # a discrete attribute
])
def test_a_bad_field_is_refused_by_name(stacking, field, value, message):
    text = refusal(stacking, with_order(stacking, **{field: value}))
    assert "order:c2-c3:size" in text and re.search(message, text), text


def test_its_sentence_and_label():
    assert LARGER.sentence() == "c3's size must be larger than c2's (by at least 0.002)"
    smaller = dataclasses.replace(LARGER, larger=False)
    assert smaller.sentence() == "c3's size must be smaller than c2's (by at least 0.002)"
    assert (LARGER.label(), smaller.label()) == ("larger size", "smaller size")
    assert LARGER.shown_attributes() == ("size",)


def test_the_mask_agrees_with_holds_on_every_pair(stacking):
    mask = assert_mask_agrees_with_holds(stacking, LARGER, sized(0.04, 0.05, 0.041, None, "x"))
    assert mask[0].tolist() == [False, True, False, False, False]  # 0.041 is not 0.002 larger
    assert not mask[:, 3].any() and not mask[3].any()  # a missing size orders nothing
    smaller = dataclasses.replace(LARGER, larger=False)
    assert assert_mask_agrees_with_holds(stacking, smaller, sized(0.05, 0.04))[0, 1]


@pytest.mark.parametrize("slacks, inside", [(0.0, True), (-0.5, True), (-3.0, False)])
def test_the_margin_is_inclusive_with_the_one_slack(stacking, slacks, inside):
    target = float(0.04 + 0.002 + slacks * slack(0.002))
    mask = assert_mask_agrees_with_holds(stacking, LARGER, sized(0.04, target))
    assert bool(mask[0, 1]) is inside

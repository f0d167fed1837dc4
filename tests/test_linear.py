"""A linear relation of a continuous attribute between two groups (constraints/linear.py)."""

import dataclasses
import re

import pytest
from builders import cube, scene_of
from kind_checks import assert_mask_agrees_with_holds, edge, refusal

from kfsem_csp.model.constraints import LinearRelation, edge_kind
from kfsem_csp.precision import slack

SIZE = LinearRelation(groups=("c2", "c4"), attribute="size", slope=1.0, intercept=-0.01,
                      tolerance=0.003, correlation=1.0,
                      evidence={"independent": [0.05, 0.06], "dependent": [0.04, 0.05]})


def sized(*sizes):
    room = scene_of(*(cube(f"O{i}", "red", y=0.1 * i) for i in range(1, len(sizes) + 1)))
    return dataclasses.replace(room, attributes={**room.attributes, "size": tuple(sizes)})


def test_the_id_names_the_groups_and_the_attribute():
    assert SIZE.id == "linear:c2-c4:size" and SIZE.kind == SIZE.tag == "linear"
    assert edge_kind("linear") is LinearRelation


def test_the_json_form_round_trips():
    entry = SIZE.to_json()
    assert entry == {"kind": "linear", "attribute": "size", "slope": 1.0, "intercept": -0.01,
                     "tolerance": 0.003, "correlation": 1.0,
                     "evidence": {"independent": [0.05, 0.06], "dependent": [0.04, 0.05]}}
    again = LinearRelation.from_json(("c2", "c4"), entry)
    assert again == SIZE and again.to_json() == entry


@pytest.mark.parametrize("field, value, message", [
    ("slope", "one", "'slope' is 'one'"),
    ("intercept", None, "'intercept' is null, expected a number"),  # as JSON shows it
    ("tolerance", -0.001, "'tolerance' is -0.001.*at least 0"),
    ("correlation", 1.5, "'correlation' is 1.5.*at most 1"),
    ("attribute", "shape", "'attribute' is 'shape'"),  # a discrete attribute
])
def test_a_bad_field_is_refused_by_name(bundled_models, field, value, message):
    text = refusal(bundled_models["sorting"],
                   lambda d: edge(d, "linear:c2-c4:size").update({field: value}))
    assert "linear:c2-c4:size" in text and re.search(message, text), text


def test_its_sentence_and_label():
    assert SIZE.sentence() == "c4's size must be 1 x c2's - 0.01 (within 0.003)"
    assert SIZE.label() == "size = 1 x size - 0.01"
    rising = dataclasses.replace(SIZE, slope=0.5, intercept=0.08)
    assert rising.sentence() == "c4's size must be 0.5 x c2's + 0.08 (within 0.003)"
    assert SIZE.shown_attributes() == ("size",)


def test_the_mask_agrees_with_holds_on_every_pair(stacking):
    # sources in rows, targets in columns: target = source - 0.01 within 0.003
    mask = assert_mask_agrees_with_holds(stacking, SIZE, sized(0.05, 0.04, 0.042, None, "0.04"))
    assert mask[0].tolist() == [False, True, True, False, False]  # 0.04 and 0.042 for 0.05
    assert not mask[:, 3].any() and not mask[3].any()  # a missing size relates to nothing
    assert not mask[:, 4].any() and not mask[4].any()  # nor does a string


@pytest.mark.parametrize("side", [-1, +1])
@pytest.mark.parametrize("slacks, inside", [(0.0, True), (0.5, True), (3.0, False)])
def test_a_residual_of_the_tolerance_is_inclusive_with_the_one_slack(stacking, side, slacks,
                                                                     inside):
    source = 0.05
    target = float(source - 0.01 + side * (0.003 + slacks * slack(0.003)))
    mask = assert_mask_agrees_with_holds(stacking, SIZE, sized(source, target))
    assert bool(mask[0, 1]) is inside


@pytest.mark.parametrize("intercept", [1e-17, -1e-17, 0.0, -0.0])
def test_an_intercept_that_reads_as_zero_is_plus_zero_whatever_its_sign(intercept):
    nearly = dataclasses.replace(SIZE, intercept=intercept)
    assert nearly.sentence() == "c4's size must be 1 x c2's + 0 (within 0.003)"
    assert nearly.label() == "size = 1 x size + 0"

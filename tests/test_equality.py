"""Equal discrete values between groups, one edge per link of a chain (constraints/equality.py)."""

import dataclasses
import re

import pytest
from builders import cube, cylinder, scene_of
from kind_checks import assert_mask_agrees_with_holds, edge, refusal

from kfsem_csp.model.constraints import EqualityChain, edge_kind

COLOR = EqualityChain(groups=("c2", "c3"), attribute="color", chain=("c2", "c3"),
                      evidence={"values": ["red", "blue"]})


def three_objects(color):
    room = scene_of(cube("O1", "red"), cylinder("O2", "red"), cube("O3", "red", y=0.0))
    return dataclasses.replace(room, attributes={**room.attributes, "color": color})


def test_the_id_names_the_link_and_the_attribute():
    assert COLOR.id == "equal:c2-c3:color" and (COLOR.source, COLOR.target) == ("c2", "c3")
    assert COLOR.kind == COLOR.tag == "equal" and edge_kind("equal") is EqualityChain


def test_the_json_form_round_trips():
    entry = COLOR.to_json()
    assert entry == {"kind": "equal", "attribute": "color", "chain": ["c2", "c3"],
                     "evidence": {"values": ["red", "blue"]}}
    again = EqualityChain.from_json(("c2", "c3"), entry)
    assert again == COLOR and again.to_json() == entry and again.evidence == COLOR.evidence


def test_a_bundled_chain_of_three_loads_as_two_links(bundled_models):
    links = [c for c in bundled_models["sorting"].constraints() if c.id.startswith("equal:")
             and c.attribute == "shape"]
    assert [c.id for c in links] == ["equal:c2-c4:shape", "equal:c4-c6:shape"]
    assert all(c.chain == ("c2", "c4", "c6") for c in links)


@pytest.mark.parametrize("field, value, message", [
    ("attribute", "size", "'attribute' is 'size'"),  # a continuous attribute
    ("attribute", "weight", "'attribute' is 'weight'"),
    ("chain", ["c3", "c2"], "'chain'"),
    ("chain", ["c2", "c9"], r"'chain\[1\]' is 'c9'"),
    ("chain", "c2", "'chain'"),
])
def test_a_bad_field_is_refused_by_name(stacking, field, value, message):
    text = refusal(stacking, lambda d: edge(d, "equal:c2-c3:color").update({field: value}))
    assert "equal:c2-c3:color" in text and re.search(message, text), text


def test_a_missing_field_is_refused_by_name(stacking):
    text = refusal(stacking, lambda d: edge(d, "equal:c2-c3:color").pop("chain"))
    assert "'chain' is missing" in text


def test_its_sentence_and_label():
    assert COLOR.sentence() == "c2 and c3 must have the same color"
    assert COLOR.label() == "same color" and COLOR.shown_attributes() == ("color",)
    assert COLOR.partner_form() is None


@pytest.mark.parametrize("color", [
    ("red", "red", "blue"),
    ("red", None, None),  # missing values are equal to nothing, not to each other
    ("1", 1, True),  # three values of three types
    (1, 1, 2),
])
def test_the_mask_agrees_with_holds_on_every_pair(stacking, color):
    mask = assert_mask_agrees_with_holds(stacking, COLOR, three_objects(color))
    for i, a in enumerate(color):
        for j, b in enumerate(color):
            assert mask[i, j] == (a is not None and type(a) is type(b) and a == b)

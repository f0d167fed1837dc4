"""Spatial relations between a keyframe group's object and a situational one (constraints/spatial.py)."""

import re

import numpy as np
import pytest
from builders import cube, scene_of, toy
from kind_checks import assert_mask_agrees_with_holds, edge, node, refusal

from kfsem_csp import ModelFileError
from kfsem_csp.model.constraints import SpatialRelation, edge_kind
from kfsem_csp.reproduce.scene_typing import scene_columns

ON = SpatialRelation(groups=("c2", "c4"), relation="on",
                     evidence={"objects": [["O5", "O2"], ["O4", "O1"]]})


def relation(name):
    return SpatialRelation(groups=("c2", "c4"), relation=name)


def a_room():
    """A cube on a box, a ball on a plate, a cube next to the box, a cube far away."""
    return scene_of(cube("O1", "red", x=0.4, y=-0.2, z=0.12),
                    toy("O2", 0.4, -0.2, color="white", shape="box", size=0.1),
                    toy("O3", 0.8, 0.2, color="red", shape="plate", size=0.12),
                    toy("O4", 0.8, 0.2, color="white", shape="ball", size=0.03, z=0.135),
                    cube("O5", "blue", x=0.4, y=-0.12),
                    cube("O6", "green", x=2.0, y=2.0))


def test_the_id_names_source_relation_and_target():
    assert ON.id == "relation:c2-on-c4" == SpatialRelation.key("c2", "on", "c4")
    assert ON.kind == ON.tag == "relation" and edge_kind("relation") is SpatialRelation


def test_the_json_form_round_trips():
    entry = ON.to_json()
    assert entry == {"kind": "relation", "relation": "on",
                     "evidence": {"objects": [["O5", "O2"], ["O4", "O1"]]}}
    assert SpatialRelation.from_json(("c2", "c4"), entry) == ON


def test_a_bad_relation_is_refused_by_name(bundled_models):
    text = refusal(bundled_models["serving"],
                   lambda d: edge(d, "relation:c2-on-c4").update(relation="under"))
    assert "relation:c2-on-c4" in text and re.search("'relation' is 'under'", text), text


def test_a_relation_its_situational_group_does_not_have_is_refused(bundled_models):
    def edit(document):
        node(document, "c4")["relation"] = "next_to"

    text = refusal(bundled_models["serving"], edit)
    assert "group 'c4'" in text and "'relation:c2-next_to-c4'" in text, text


@pytest.mark.parametrize("name, sentence, label, partners", [
    ("on", "c2 must be on or in c4", "on", "O1 is on or in O2, O3"),
    ("has", "c4 must be on or in c2", "has", "on or in O1: O2, O3"),
    ("next_to", "c2 must be next to c4", "next to", "next to O1: O2, O3"),
])
def test_sentences_labels_and_partner_forms(name, sentence, label, partners):
    assert relation(name).sentence() == sentence and relation(name).label() == label
    assert relation(name).partner_form().format("O1", "O2, O3") == partners


@pytest.mark.parametrize("name, pairs", [
    ("on", {(0, 1), (3, 2)}),  # the cube on the box, the ball on the plate
    ("has", {(1, 0), (2, 3)}),
    # the box and the cube 1 cm beside it; the cube on the box stands above it, not beside
    ("next_to", {(1, 4), (4, 1)}),
])
def test_the_mask_agrees_with_holds_on_every_pair(stacking, name, pairs):
    mask = assert_mask_agrees_with_holds(stacking, relation(name), a_room())
    found = {(int(i), int(j)) for i, j in zip(*np.nonzero(mask)) if i != j}
    assert found == pairs and not mask[5].any() and not mask[:, 5].any()


def test_an_unknown_relation_has_no_mask(stacking):
    every = np.arange(6)
    with pytest.raises(ModelFileError, match="unknown spatial relation"):
        relation("under").pair_mask(scene_columns(stacking, a_room()), every, every,
                                    stacking.config)

"""Identity: two groups select one object, or two different ones (constraints/identity.py)."""

import numpy as np
import pytest
from builders import cube, scene_of
from kind_checks import assert_mask_agrees_with_holds, edge, refusal

from kfsem_csp.model.constraints import DistinctObject, SameObject, edge_kind
from kfsem_csp.model.describe import COUNTED
from kfsem_csp.verify.candidate_matrix import NOT_IN_PAPER

EVIDENCE = {"objects": [["O1", "O1"], ["O2", "O2"]]}
SAME = SameObject(groups=("c3", "c5"), evidence=EVIDENCE)
DISTINCT = DistinctObject(groups=("c2", "c3"))
THREE = np.array([0, 1, 2])


def three_cubes():
    return scene_of(cube("O1", "red"), cube("O2", "red", y=0.0), cube("O3", "red", y=0.2))


@pytest.mark.parametrize("constraint, kind, id_", [(SAME, "same_object", "same:c3-c5"),
                                                   (DISTINCT, "distinct_object", "distinct:c2-c3")])
def test_ids_kinds_and_the_json_form(constraint, kind, id_):
    assert constraint.id == id_ and constraint.kind == constraint.tag == kind
    assert edge_kind(kind) is type(constraint) and kind in NOT_IN_PAPER
    entry = constraint.to_json()
    assert entry == {"kind": kind, "evidence": EVIDENCE if constraint is SAME else {}}
    assert type(constraint).from_json(constraint.groups, entry) == constraint


def test_sentences_labels_and_the_summarys_count():
    assert SAME.sentence() == "c3 and c5 must be the same object" and SAME.label() == "same object"
    assert DISTINCT.sentence() == "c2 and c3 must be different objects"
    assert DistinctObject.count_line(3) == "3 pairs of groups must be different objects"
    assert "distinct_object" in COUNTED and "same_object" not in COUNTED


def test_the_identity_trait():
    assert (SAME.identity, DISTINCT.identity) == ("same", "distinct")
    assert not SAME.has_pair_set and not DISTINCT.has_pair_set


def test_a_pair_cannot_be_both_same_and_distinct(bundled_models):
    def edit(document):
        same = {**edge(document, "distinct:c2-c3"), "kind": "same_object", "key": "same:c2-c3"}
        document["edges"].append(same)

    text = refusal(bundled_models["stacking"], edit)
    assert "groups 'c2' and 'c3' cannot also be" in text, text


def test_an_identity_with_an_extra_field_is_refused_by_name(bundled_models):
    text = refusal(bundled_models["sorting"], lambda d: edge(d, "same:c3-c5").update(margin=1))
    assert "same:c3-c5" in text and "unknown key(s) 'margin'" in text


@pytest.mark.parametrize("constraint", [SAME, DISTINCT])
def test_the_mask_agrees_with_holds_on_every_pair(stacking, constraint):
    mask = assert_mask_agrees_with_holds(stacking, constraint, three_cubes())
    assert mask.tolist() == (np.eye(3, dtype=bool) == (constraint is SAME)).tolist()


def test_same_object_narrows_both_groups_to_their_common_candidates():
    rows, cols = SAME.narrow(np.array([0, 1, 3]), np.array([1, 2, 3]), masks=None)
    assert rows.tolist() == cols.tolist() == [1, 3]


def test_distinct_objects_leave_the_narrowing_to_cp_sat():
    rows, cols = DISTINCT.narrow(np.array([1]), np.array([1]), masks=None)
    assert rows.tolist() == cols.tolist() == [1]


@pytest.mark.parametrize("partners, rejected", [([1], True), ([0, 1], False), ([], False)])
def test_distinct_rejects_an_object_only_when_it_is_the_others_one_candidate(partners, rejected):
    # with no candidate at all, the other group's domain is the reason, not this constraint
    assert DISTINCT.rejects(1, True, np.array(partners, dtype=int), masks=None) is rejected


class Recorder:
    def __init__(self):
        self.calls = []

    def allow_pairs(self, constraint, literal):
        self.calls.append(("allow_pairs", constraint.id, literal))

    def same_object(self, constraint, literal):
        self.calls.append(("same_object", constraint.id, literal))

    def different_objects(self, constraint, literal):
        self.calls.append(("different_objects", constraint.id, literal))


def test_each_identity_chooses_its_own_encoding():
    recorder = Recorder()
    SAME.encode(recorder, "l1")
    DISTINCT.encode(recorder, "l2")
    assert recorder.calls == [("same_object", "same:c3-c5", "l1"),
                              ("different_objects", "distinct:c2-c3", "l2")]

"""The constraint-kind protocol's shared behaviour and helpers (model/constraints/base.py)."""

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest

from kfsem_csp.model.constraints import DistinctObject, PairConstraint, ValueDomain
from kfsem_csp.model.constraints.base import frozen, number_text, real_number, same_value, thawed
from kfsem_csp.pair_sets import SparsePairs


@pytest.mark.parametrize("value, text", [(0.035, "0.035"), (0.1 + 0.2, "0.3"), (-0.0, "0"),
                                         (1e-17, "0"), (123456.0, "1.235e+05"), (2, "2"),
                                         (-0.01, "-0.01")])
def test_number_shows_four_significant_digits_without_residue(value, text):
    assert number_text(value) == text


def test_frozen_is_a_read_only_deep_copy_and_thawed_its_json_form():
    tree = {"values": [1, [2, 3]], "inner": {"a": ("x",)}}
    cold = frozen(tree)
    assert isinstance(cold, MappingProxyType) and cold["values"] == (1, (2, 3))
    with pytest.raises(TypeError):
        cold["values"] = []  # type: ignore[index]
    tree["values"].append(4)
    assert cold["values"] == (1, (2, 3))  # a copy, not a view
    assert thawed(cold) == {"values": [1, [2, 3]], "inner": {"a": ["x"]}}
    assert thawed(frozen("text")) == "text"


@pytest.mark.parametrize("a, b, same", [
    ("red", "red", True), (1, 1, True), ("1", 1, False), (True, 1, False), (1, 1.0, False),
    (None, None, False), ("red", None, False),
])
def test_same_value_is_discrete_equality_of_one_type(a, b, same):
    assert same_value(a, b) is same


@pytest.mark.parametrize("value, real", [(1, 1.0), (0.5, 0.5), (np.float64(0.25), 0.25),
                                         (True, None), (np.bool_(True), None), ("0.5", None),
                                         (None, None)])
def test_real_number_accepts_numbers_only(value, real):
    assert real_number(value) == real and (real is None or type(real_number(value)) is float)


def test_a_constraint_is_frozen_and_its_evidence_read_only():
    constraint = DistinctObject(groups=["c2", "c3"], evidence={"objects": [["A", "B"]]})
    assert constraint.groups == ("c2", "c3")  # lists become tuples
    with pytest.raises(dataclasses.FrozenInstanceError):
        constraint.groups = ("c3", "c2")  # type: ignore[misc]
    with pytest.raises(TypeError):
        constraint.evidence["objects"] = ()  # type: ignore[index]


def test_evidence_does_not_make_two_constraints_differ():
    a = DistinctObject(groups=("c2", "c3"), evidence={"objects": [["A", "B"]]})
    assert a == DistinctObject(groups=("c2", "c3")) and "evidence" not in repr(a)


def test_the_protocols_defaults():
    domain = ValueDomain(groups=("c2",), attribute="shape", value="cube")
    assert domain.label() == domain.domain_text() and domain.shown_attributes() == ()
    assert domain.informative > DistinctObject.informative
    pair = DistinctObject(groups=("c2", "c3"))
    assert (pair.source, pair.target) == ("c2", "c3") and pair.partner_form() is None


def test_a_kind_that_says_nothing_has_no_advice_no_identity_and_a_pair_set():
    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Plain(PairConstraint):
        tag = "plain_for_the_base_test"

    plain = Plain(groups=("a", "b"))
    assert plain.suggestion(3) is None and plain.identity is None and plain.has_pair_set
    assert plain.equal_values_of() is None and plain.ordered_values_of() is None
    assert not hasattr(plain, "to_json")  # a stored form is a StoredEdge's


class Masks:
    """A PairMasks of fixed pairs over objects 0..2: (0, 0) and (2, 1)."""

    def pair_set(self, constraint, rows, cols):
        return SparsePairs.of([0, 2], [0, 1])


def test_a_pair_kind_narrows_to_the_objects_with_a_partner_and_rejects_those_without():
    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Table(PairConstraint):
        tag = "table_for_the_base_test"
        kind = "table"

    table = Table(groups=("a", "b"))
    rows, cols = table.narrow(np.array([0, 1, 2]), np.array([0, 1, 2]), Masks())
    assert rows.tolist() == [0, 2] and cols.tolist() == [0, 1]
    assert table.rejects(1, True, np.array([0, 1, 2]), Masks())
    assert not table.rejects(1, False, np.array([0, 1, 2]), Masks())  # 2 -> 1 as its target
    assert Table.count_line(2) == "2 constraints of kind table"

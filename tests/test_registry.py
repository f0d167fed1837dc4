"""The one registry of constraint kinds, by the tag of their JSON form (constraints/registry.py)."""

from dataclasses import dataclass
from typing import ClassVar

import pytest

from kfsem_csp.model.constraints import (
    DistinctObject,
    EqualityChain,
    LinearRelation,
    ObjectConstraint,
    PairConstraint,
    RangeDomain,
    SameObject,
    SpatialRelation,
    StoredDomain,
    StoredEdge,
    ValueDomain,
    domain_kind,
    domain_kinds,
    edge_kind,
    edge_kinds,
    register,
    unregister,
)
from kfsem_csp.model.constraints.base import Constraint


def test_the_built_in_kinds_are_registered_by_tag():
    assert domain_kinds()["discrete"] is ValueDomain and domain_kinds()["continuous"] is RangeDomain
    edges = edge_kinds()
    for kind in (EqualityChain, LinearRelation, SpatialRelation, SameObject, DistinctObject):
        assert edges[kind.tag] is kind and edge_kind(kind.tag) is kind
    assert domain_kind("discrete") is ValueDomain


def test_an_unknown_tag_is_a_key_error():
    with pytest.raises(KeyError):
        edge_kind("far_apart")
    with pytest.raises(KeyError):
        domain_kind("relation")  # an edge's tag is no domain's


def test_the_tables_handed_out_are_copies():
    domain_kinds().clear()
    edge_kinds().pop("equal")
    assert edge_kind("equal") is EqualityChain and domain_kind("discrete") is ValueDomain


@dataclass(frozen=True, kw_only=True)
class Far(StoredEdge):
    tag: ClassVar[str] = "far_for_the_registry_test"
    kind: ClassVar[str] = "far"


@dataclass(frozen=True, kw_only=True)
class Odd(StoredDomain):
    tag: ClassVar[str] = "odd_for_the_registry_test"
    attribute_kind: ClassVar[str] = "discrete"


@pytest.mark.parametrize("kind, table, find", [(Far, edge_kinds, edge_kind),
                                               (Odd, domain_kinds, domain_kind)])
def test_a_kind_registers_in_its_familys_table_and_unregisters(kind, table, find):
    try:
        assert register(kind) is kind  # a class decorator
        assert find(kind.tag) is kind and list(table())[-1] == kind.tag
        assert register(kind) is kind  # again: no change
    finally:
        unregister(kind)
    assert kind.tag not in table()
    unregister(kind)  # forgetting twice is harmless


def test_a_second_kind_with_a_taken_tag_is_refused():
    @dataclass(frozen=True, kw_only=True)
    class Impostor(StoredEdge):
        tag: ClassVar[str] = "equal"

    with pytest.raises(ValueError, match="tag 'equal' is registered already \\(EqualityChain\\)"):
        register(Impostor)
    assert edge_kind("equal") is EqualityChain


def test_a_kind_of_neither_family_is_refused():
    @dataclass(frozen=True, kw_only=True)
    class Loose(Constraint):
        tag: ClassVar[str] = "loose"

    with pytest.raises(TypeError, match="Loose has no stored form"):
        register(Loose)


@pytest.mark.parametrize("family", [ObjectConstraint, PairConstraint])
def test_a_kind_without_a_stored_form_is_refused(family):
    @dataclass(frozen=True, kw_only=True)
    class Unstored(family):  # type: ignore[valid-type, misc]
        tag: ClassVar[str] = "unstored"

    with pytest.raises(TypeError, match="Unstored has no stored form: a kind model files hold "
                                        "is a StoredDomain or a StoredEdge"):
        register(Unstored)
    assert "unstored" not in domain_kinds() and "unstored" not in edge_kinds()

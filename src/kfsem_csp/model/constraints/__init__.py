"""The kinds of learned constraint, one class each, behind one protocol and one registry."""

from .base import Constraint, ObjectConstraint, PairConstraint, PairEncoder, PairMasks
from .domains import RangeDomain, ValueDomain
from .equality import EqualityChain
from .identity import DistinctObject, SameObject
from .linear import LinearRelation
from .order import OrderRelation
from .registry import domain_kind, domain_kinds, edge_kind, edge_kinds, register, unregister
from .spatial import SpatialRelation
from .stored import JsonField, StoredDomain, StoredEdge

__all__ = [
    "Constraint",
    "ObjectConstraint",
    "PairConstraint",
    "PairEncoder",
    "PairMasks",
    "JsonField",
    "StoredDomain",
    "StoredEdge",
    "ValueDomain",
    "RangeDomain",
    "EqualityChain",
    "LinearRelation",
    "OrderRelation",
    "SpatialRelation",
    "SameObject",
    "DistinctObject",
    "register",
    "unregister",
    "domain_kinds",
    "edge_kinds",
    "domain_kind",
    "edge_kind",
]

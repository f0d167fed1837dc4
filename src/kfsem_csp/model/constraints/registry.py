"""One registry of constraint kinds: by the ``kind`` tag of their JSON form.

Domains (:class:`~.base.ObjectConstraint`) are found by their entry's tag under a group's
``unary``; pair constraints (:class:`~.base.PairConstraint`) by their edge's ``kind``.
Registering a kind is all it takes for models and model files to hold it, and for the
compiler, the checker, the candidate matrix and explanations to handle it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from .base import Constraint, ObjectConstraint, PairConstraint

__all__ = ["register", "unregister", "domain_kinds", "edge_kinds", "domain_kind", "edge_kind"]

_DOMAINS: dict[str, type[ObjectConstraint]] = {}
_EDGES: dict[str, type[PairConstraint]] = {}

K = TypeVar("K", bound="type[Constraint]")


def _table(kind: type[Constraint]) -> dict:
    from .base import ObjectConstraint, PairConstraint

    if issubclass(kind, ObjectConstraint):
        return _DOMAINS
    if issubclass(kind, PairConstraint):
        return _EDGES
    raise TypeError(f"{kind.__name__} is neither an ObjectConstraint nor a PairConstraint")


def register(kind: K) -> K:
    """Make a constraint kind known by its ``tag`` (a class decorator)."""
    table = _table(kind)
    if kind.tag in table and table[kind.tag] is not kind:
        raise ValueError(f"a constraint kind with tag {kind.tag!r} is registered already "
                         f"({table[kind.tag].__name__})")
    table[kind.tag] = kind
    return kind


def unregister(kind: type[Constraint]) -> None:
    """Forget a kind registered with :func:`register` (tests that define their own)."""
    _table(kind).pop(kind.tag, None)


def domain_kinds() -> dict[str, type[ObjectConstraint]]:
    """Tag -> domain kind, in registration order."""
    return dict(_DOMAINS)


def edge_kinds() -> dict[str, type[PairConstraint]]:
    """Tag -> pair-constraint kind, in registration order."""
    return dict(_EDGES)


def domain_kind(tag: str) -> type[ObjectConstraint]:
    """The domain kind of a ``unary`` entry's tag (``KeyError`` when unknown)."""
    return _DOMAINS[tag]


def edge_kind(tag: str) -> type[PairConstraint]:
    """The pair-constraint kind of an edge's tag (``KeyError`` when unknown)."""
    return _EDGES[tag]

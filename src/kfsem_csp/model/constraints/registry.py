"""One registry of constraint kinds: by the ``kind`` tag of their JSON form.

Domains (:class:`~.stored.StoredDomain`) are found by their entry's tag under a group's
``unary``; pair constraints (:class:`~.stored.StoredEdge`) by their edge's ``kind``. Only
kinds with a stored form are registered.
Registering a kind is all it takes for models and model files to hold it, and for the
compiler, the checker, the candidate matrix and explanations to handle it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from .base import Constraint
    from .stored import StoredDomain, StoredEdge

__all__ = ["register", "unregister", "domain_kinds", "edge_kinds", "domain_kind", "edge_kind"]

_DOMAINS: dict[str, type[StoredDomain]] = {}
_EDGES: dict[str, type[StoredEdge]] = {}

K = TypeVar("K", bound="type[Constraint]")


def _table(kind: type[Constraint]) -> dict:
    from .stored import StoredDomain, StoredEdge

    if issubclass(kind, StoredDomain):
        return _DOMAINS
    if issubclass(kind, StoredEdge):
        return _EDGES
    raise TypeError(f"{kind.__name__} has no stored form: a kind model files hold is a "
                    "StoredDomain or a StoredEdge")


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


def domain_kinds() -> dict[str, type[StoredDomain]]:
    """Tag -> domain kind, in registration order."""
    return dict(_DOMAINS)


def edge_kinds() -> dict[str, type[StoredEdge]]:
    """Tag -> pair-constraint kind, in registration order."""
    return dict(_EDGES)


def domain_kind(tag: str) -> type[StoredDomain]:
    """The domain kind of a ``unary`` entry's tag (``KeyError`` when unknown)."""
    return _DOMAINS[tag]


def edge_kind(tag: str) -> type[StoredEdge]:
    """The pair-constraint kind of an edge's tag (``KeyError`` when unknown)."""
    return _EDGES[tag]

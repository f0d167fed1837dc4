"""The constraints between each pair of groups, taken together as one relation.

Each learned pair constraint alone may leave every object a partner while together they
leave none (toys of one shape in sizes 8/6/4 cm and another in 7/5/3 cm: every toy has a
same-shape partner and a partner 1 cm smaller, never one toy that is both). Propagation,
the search and the CP-SAT encoding therefore see, for each pair of groups, one
:class:`Relation`: the conjunction of its constraints' pair sets
(:func:`~kfsem_csp.pair_sets.conjunction`, built sparsely), while every constraint keeps
its own guard where an explanation must be able to take it out. The identities stay
relations of their own: "same object" compares indices, and "different objects" is the
all-different's job.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from ..model.constraints import Constraint, PairConstraint
from ..pair_sets import PairSet

__all__ = ["Relation", "RelationSets", "relations_of", "cliques", "distinct_cliques",
           "all_different_possible"]


class RelationSets(Protocol):
    """Where a relation's pair set comes from (the scene's cache, or a compiled problem)."""

    def pair_set(self, constraint: PairConstraint | Relation, rows: np.ndarray,
                 cols: np.ndarray) -> PairSet:
        ...  # pragma: no cover


@dataclass(frozen=True, eq=False)
class Relation:
    """The pair constraints between two groups, as one: ``groups`` is its first member's
    (source, target); a member the other way round is read backwards."""

    members: tuple[PairConstraint, ...]

    @property
    def groups(self) -> tuple[str, str]:
        source, target = self.members[0].groups
        return source, target

    @property
    def source(self) -> str:
        return self.groups[0]

    @property
    def target(self) -> str:
        return self.groups[1]

    @functools.cached_property  # a key asked for at every step of a search
    def id(self) -> str:
        return " & ".join(self.ids)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(c.id for c in self.members)

    @property
    def identity(self) -> Literal["same", "distinct"] | None:
        """"same" or "distinct" for an identity (always a relation of its own), else None."""
        return self.members[0].identity

    @property
    def has_pair_set(self) -> bool:
        return self.identity is None

    def backwards(self, member: PairConstraint) -> bool:
        """Whether ``member`` reads the relation's groups the other way round."""
        return member.groups != self.groups

    def narrow(self, rows: np.ndarray, cols: np.ndarray,
               masks: RelationSets) -> tuple[np.ndarray, np.ndarray]:
        """The candidates of source and target that keep a partner under every member."""
        if self.identity is not None:
            return self.members[0].narrow(rows, cols, masks)
        return masks.pair_set(self, rows, cols).narrow(rows, cols)


def relations_of(constraints: Sequence[Constraint]) -> tuple[Relation, ...]:
    """The pair constraints among ``constraints`` as relations, in the order of their
    first members: one per pair of groups for the kinds with pair sets, one per identity."""
    by_pair: dict[frozenset[str], list[PairConstraint]] = {}
    relations: list[list[PairConstraint]] = []
    for c in constraints:
        if not isinstance(c, PairConstraint):
            continue
        if c.identity is not None:
            relations.append([c])
            continue
        key = frozenset(c.groups)
        if key not in by_pair:
            by_pair[key] = []
            relations.append(by_pair[key])
        by_pair[key].append(c)
    return tuple(Relation(tuple(members)) for members in relations)


def cliques(neighbours: dict[str, set[str]], order: list[str]) -> list[list[str]]:
    """The maximal cliques (of two groups or more) of a small graph, each in ``order``, in
    order of their members (Bron and Kerbosch, 1973, with Tomita's pivot)."""
    found: list[list[str]] = []

    def grow(clique: set[str], candidates: set[str], excluded: set[str]) -> None:
        if not candidates and not excluded:
            found.append(sorted(clique, key=order.index))
            return
        pivot = max(sorted(candidates | excluded, key=order.index),
                    key=lambda u: len(candidates & neighbours[u]))
        for g in sorted(candidates - neighbours[pivot], key=order.index):
            grow(clique | {g}, candidates & neighbours[g], excluded & neighbours[g])
            candidates = candidates - {g}
            excluded = excluded | {g}

    linked = {g for g in order if neighbours[g]}
    if linked:
        grow(set(), linked, set())
    return sorted(found, key=lambda c: [order.index(g) for g in c])


def distinct_cliques(relations: Sequence[Relation], order: Sequence[str]) -> list[list[str]]:
    """The maximal cliques of the groups that must select different objects (do not
    change the list: it is shared)."""
    pairs = tuple(r.groups for r in relations if r.identity == "distinct")
    return _distinct_cliques(pairs, tuple(order))


@functools.lru_cache(maxsize=256)  # asked at every step of a search, of the same groups
def _distinct_cliques(pairs: tuple[tuple[str, str], ...], order: tuple[str, ...]
                      ) -> list[list[str]]:
    neighbours: dict[str, set[str]] = {g: set() for g in order}
    for a, b in pairs:
        neighbours[a].add(b)
        neighbours[b].add(a)
    return cliques(neighbours, list(order))


def all_different_possible(domains: Sequence[np.ndarray]) -> bool:
    """Whether each domain can take an object of its own (a system of distinct
    representatives; Hall, 1935).

    Only the domains with fewer objects than there are domains can block one: matched first
    (augmenting paths; Kuhn, 1955), the others always find an object left. So the check
    costs nothing like the domains' sizes, only the small ones'.
    """
    small = [d.tolist() for d in domains if d.size < len(domains)]
    owner: dict[int, int] = {}  # object -> the small domain it is matched to

    def augment(k: int, seen: set[int]) -> bool:
        for obj in small[k]:
            if obj not in seen:
                seen.add(obj)
                if obj not in owner or augment(owner[obj], seen):
                    owner[obj] = k
                    return True
        return False

    return all(augment(k, set()) for k in range(len(small)))

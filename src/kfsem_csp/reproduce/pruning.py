"""Compilation pass 3: cut each group's domain to the objects some grouping may use.

Domains first keep the objects that pass their group's unary constraints; then every
relation between two groups (:mod:`.relations`: all the pair constraints between them,
taken together) narrows both groups' candidates until nothing changes (arc consistency
over the conjunctions, which also drops objects that each constraint alone would keep).
A plate with one fruit on it makes that fruit the only candidate for "the fruit on the
plate" before any 2,000 x 2,000 mask is built.
Sound: only objects no grouping of these constraints can use are dropped.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from ..deadline import Deadline
from ..model.constraints import Constraint, ObjectConstraint
from .masks import MaskCache
from .relations import (
    Relation,
    RelationSets,
    all_different_possible,
    distinct_cliques,
    relations_of,
)

__all__ = ["propagate", "arc_consistency"]


def propagate(groups: Sequence[str], constraints: Sequence[Constraint], masks: MaskCache,
              deadline: Deadline | None = None, *, arcs: bool = True
              ) -> tuple[dict[str, np.ndarray], frozenset[str]]:
    """Candidate objects per group: unary filters, then (``arcs``) arc consistency to a
    fixpoint.

    Returns the candidates and the ids of the constraints that dropped any
    object: those alone reach the same domains, so with them an explanation
    needs none of the others to account for the pruning.
    """
    n = masks.columns.scene.n_objects
    alive = {g: np.ones(n, dtype=bool) for g in groups}
    pruned_by: set[str] = set()
    for c in constraints:
        if isinstance(c, ObjectConstraint):
            if deadline is not None:
                deadline.check()  # each mask reads the whole scene
            mask = masks.unary(c)
            if not mask[alive[c.group]].all():
                pruned_by.add(c.id)
            alive[c.group] &= mask
    candidates = {g: np.flatnonzero(mask) for g, mask in alive.items()}
    if not arcs:
        return candidates, frozenset(pruned_by)
    candidates, narrowed_by = arc_consistency(candidates, relations_of(constraints), masks,
                                              deadline)
    return candidates, frozenset(pruned_by | narrowed_by)


def _pass(relation: Relation) -> int:
    """Its pruning pass: the relations with pair sets (0) narrow before the identities (1),
    which only compare the objects left."""
    return 0 if relation.identity is None else 1


def arc_consistency(candidates: dict[str, np.ndarray], pairs: Sequence[Relation],
                    masks: RelationSets, deadline: Deadline | None = None, *,
                    cut: Collection[str] | None = None
                    ) -> tuple[dict[str, np.ndarray], set[str]]:
    """The candidates narrowed by the relations until nothing changes, and the ids of the
    constraints in those that dropped an object; stops early when a group is left none.

    Relations narrow in passes (:func:`_pass`: the mask kinds, then the
    identities; in each, the smallest domains first), repeated while any of them drops an
    object. A constraint whose two domains have not changed since it last narrowed them is
    skipped: narrowing is idempotent, so it would drop nothing. ``cut``: the candidates
    were arc consistent before these groups' domains were cut, so only the constraints on
    them need narrowing at first.
    """
    candidates = dict(candidates)
    narrowed_by: set[str] = set()
    differ = distinct_cliques(pairs, list(candidates))
    passes = [[c for c in pairs if _pass(c) == number]
              for number in sorted({_pass(c) for c in pairs})]
    version = dict.fromkeys(candidates, 0)  # bumped whenever a group's domain shrinks
    seen: dict[str, tuple[int, int]] = {}  # constraint id -> its groups' versions it saw
    if cut is not None:
        seen = {c.id: (0, 0) for c in pairs if c.source not in cut and c.target not in cut}
    changed = True
    while changed and all(v.size for v in candidates.values()):
        changed = False
        for members in passes:
            members = sorted(members, key=lambda c: candidates[c.source].size
                             * candidates[c.target].size)
            for c in members:
                a, b = c.groups
                if seen.get(c.id) == (version[a], version[b]):
                    continue
                if deadline is not None:
                    deadline.check()
                kept_a, kept_b = c.narrow(candidates[a], candidates[b], masks)
                dropped = False
                if kept_a.size < candidates[a].size:
                    candidates[a], version[a], dropped = kept_a, version[a] + 1, True
                if kept_b.size < candidates[b].size:
                    candidates[b], version[b], dropped = kept_b, version[b] + 1, True
                if dropped:
                    narrowed_by.update(c.ids)
                    changed = True
                seen[c.id] = (version[a], version[b])
    if all(v.size for v in candidates.values()):
        _check_all_different(candidates, differ, pairs, narrowed_by)
    return candidates, narrowed_by


def _check_all_different(candidates: dict[str, np.ndarray], differ: list[list[str]],
                         pairs: Sequence[Relation], narrowed_by: set[str]) -> None:
    """Empty a group of a clique that must select different objects and cannot (Hall's
    condition fails: three groups left two objects), adding the clique's identities to
    ``narrowed_by``: with the constraints that cut the domains, they leave no grouping."""
    for clique in differ:
        if not all_different_possible([candidates[g] for g in clique]):
            members = set(clique)
            narrowed_by.update(r.id for r in pairs
                               if r.identity == "distinct" and set(r.groups) <= members)
            candidates[min(clique, key=lambda g: candidates[g].size)] = \
                np.zeros(0, dtype=np.int64)
            return

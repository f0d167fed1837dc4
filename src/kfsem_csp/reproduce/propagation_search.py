"""Search by propagation alone: most scenes need no CP-SAT to find or list groupings.

Two numpy searches over a compiled problem's domains and pair sets, both exact and in
the documented order (groups in model order, objects in id order):

* :func:`first_grouping`: depth first, each object tried in order, arc consistency
  re-established after every choice (maintaining arc consistency). With the domains
  arc consistent it rarely backtracks; after ``budget`` dead ends it gives up
  (:class:`Undecided`) and CP-SAT decides instead.
* :func:`all_groupings`: a join, group by group: every partial grouping is extended by
  the objects its constraints with the groups already placed allow (partners listed
  from the pair sets, then checked against the others), vectorised over all partial
  groupings at once. It gives up when the partial groupings outgrow ``max_rows``.

Neither builds the CP-SAT model: when they decide, the answer costs numpy work linear
in the candidates, the allowed pairs and the groupings listed (times the dead ends, for
the depth-first search). The property tests check both against CP-SAT's enumeration and
the paper's candidate matrix.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..deadline import Deadline
from ..model.constraints import PairConstraint
from ..pair_sets import KeyIntervals, PairSet, SparsePairs
from .encoding import CompiledProblem
from .pruning import arc_consistency
from .relations import Relation

__all__ = ["Undecided", "first_grouping", "all_groupings", "DEAD_ENDS", "MAX_JOIN_ROWS"]

#: Dead ends (choices arc consistency then refutes) before the depth-first search gives up.
DEAD_ENDS = 64
#: Partial groupings the join may hold at once before it gives up.
MAX_JOIN_ROWS = 5_000_000


class Undecided(Exception):
    """Propagation did not decide within its budget; CP-SAT must."""


@dataclass(frozen=True)
class _CompiledSets:
    """The compiled problem's relation pair sets, as :meth:`Relation.narrow` asks for them."""

    sets: dict[str, PairSet]

    def pair_set(self, constraint: PairConstraint | Relation, rows: np.ndarray,
                 cols: np.ndarray) -> PairSet:
        return self.sets[constraint.id]


def first_grouping(problem: CompiledProblem, deadline: Deadline | None = None,
                   budget: int | None = None) -> np.ndarray | None:
    """The lexicographically first grouping as a row of object indices, or None when
    there is none.

    Raises
    ------
    Undecided
        After ``budget`` dead ends (default :data:`DEAD_ENDS`).
    """
    budget = DEAD_ENDS if budget is None else budget
    groups = problem.groups
    pairs = problem.relations
    sets = _CompiledSets(problem.pair_sets)
    differ: dict[str, list[str]] = {g: [] for g in groups}
    for c in pairs:
        if c.identity == "distinct":
            differ[c.source].append(c.target)
            differ[c.target].append(c.source)
    dead_ends = 0

    def extend(domains: dict[str, np.ndarray], level: int) -> np.ndarray | None:
        nonlocal dead_ends
        if level == len(groups) - 1:
            # Every other group holds one object and the domains are arc consistent (and
            # rid of the objects the others took), so each object left here completes a
            # grouping: the first is the answer.
            return np.array([domains[g][0] for g in groups], dtype=np.int64)
        group = groups[level]
        only = domains[group][0] if domains[group].size == 1 else None
        if level and only is not None and not any(only in domains[o] for o in differ[group]):
            # (a shared area) the domains are arc consistent after the choice before, and
            # no group that must differ holds the object: choosing it narrows nothing
            return extend(domains, level + 1)
        for obj in domains[group]:
            if deadline is not None:
                deadline.check()
            trial = dict(domains)
            trial[group] = np.array([obj])
            cut = [group]
            for other in differ[group]:
                kept = trial[other][trial[other] != obj]
                if kept.size < trial[other].size:
                    trial[other] = kept
                    cut.append(other)
            # Below the first level the domains are arc consistent (the choice before
            # re-established it), so only the constraints on what changed need narrowing;
            # the first level's may not be (a repetition plan narrows them), so all do.
            trial, _ = arc_consistency(trial, pairs, sets, deadline,
                                       cut=cut if level else None)
            if all(v.size for v in trial.values()):
                found = extend(trial, level + 1)
                if found is not None:
                    return found
            dead_ends += 1
            if dead_ends > budget:
                raise Undecided
        return None

    if not groups:
        return np.zeros(0, dtype=np.int64)
    if any(problem.candidates[g].size == 0 for g in groups):
        return None
    return extend(dict(problem.candidates), 0)


def _links(pairs: Sequence[Relation], placed: Sequence[str], group: str
           ) -> list[tuple[Relation, int, bool]]:
    """The relations between ``group`` and a placed group: (relation, the placed group's
    column, whether ``group`` is the relation's target)."""
    links = []
    for c in pairs:
        if c.target == group and c.source in placed:
            links.append((c, placed.index(c.source), True))
        elif c.source == group and c.target in placed:
            links.append((c, placed.index(c.target), False))
    return links


def _extension(link: tuple[Relation, int, bool], rows: np.ndarray,
               candidates: np.ndarray, sets: dict[str, PairSet], max_rows: int
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """(row, object) pairs a link allows, listed from its pair set; None when it cannot
    list them (a key interval read backwards; distinct objects)."""
    constraint, column, forward = link
    placed = rows[:, column]
    if constraint.identity == "same":
        keep = np.isin(placed, candidates)
        return np.flatnonzero(keep), placed[keep]
    pairs = sets.get(constraint.id)
    if pairs is None:
        return None
    if not forward:
        if not isinstance(pairs, SparsePairs):
            return None
        pairs = pairs.reversed()
    if pairs.count_partners(placed, candidates) > max_rows:
        raise Undecided
    return pairs.partners(placed, candidates)


def _allows(link: tuple[Relation, int, bool], rows: np.ndarray, new: np.ndarray,
            sets: dict[str, PairSet]) -> np.ndarray:
    """Elementwise: does the link allow the placed group's object with ``new``?"""
    constraint, column, forward = link
    placed = rows[:, column]
    if constraint.identity == "same":
        return placed == new
    if constraint.identity == "distinct":
        return placed != new
    pairs = sets[constraint.id]
    return pairs.contains(placed, new) if forward else pairs.contains(new, placed)


def all_groupings(problem: CompiledProblem, deadline: Deadline | None = None,
                  max_rows: int | None = None, limit: int | None = None,
                  complete: bool = False) -> np.ndarray:
    """Every grouping as rows of object indices, in lexicographic order (the first
    ``limit`` of them, when given).

    ``complete``: when the join of all of them at once would outgrow ``max_rows``, join
    them a block at a time as for a limit, instead of giving up.

    With a limit, the first group's candidates are joined a block at a time, smallest
    first, growing the block while the groupings found fall short: the first rows of a
    scene with millions of groupings are listed without joining them all. A candidate
    whose groupings alone are too many to join is split by the next group's candidates
    in the same way.

    Raises
    ------
    Undecided
        Without a limit, when the partial groupings would outgrow ``max_rows``
        (default :data:`MAX_JOIN_ROWS`). With one, the blocks get small enough.
    """
    max_rows = MAX_JOIN_ROWS if max_rows is None else max_rows
    if limit is None or not problem.groups:
        try:
            return _join(problem, problem.candidates, deadline, max_rows)[:limit]
        except Undecided:
            if not complete or not problem.groups:
                raise
            limit = sys.maxsize
    found = _first_rows(problem, problem.candidates, 0, limit, deadline, max_rows)
    if not found:
        return np.zeros((0, len(problem.groups)), dtype=np.int64)
    return np.concatenate(found)[:limit]


def _first_rows(problem: CompiledProblem, candidates: dict[str, np.ndarray], level: int,
                limit: int, deadline: Deadline | None, max_rows: int) -> list[np.ndarray]:
    """At least ``limit`` first groupings (or all), as sorted blocks in order: joined a
    block of group ``level``'s candidates at a time, the groups before it fixed to one
    object each; a single candidate too many to join is split by the next group."""
    group = problem.groups[level]
    pending = np.sort(candidates[group])
    found: list[np.ndarray] = []
    count, size = 0, 1
    while pending.size and count < limit:
        narrowed = {**candidates, group: pending[:size]}
        try:
            blocks = [_join(problem, narrowed, deadline, max_rows)]
        except Undecided:
            if size > 1:
                size //= 2
                continue
            if level + 1 == len(problem.groups):
                raise
            blocks = _first_rows(problem, narrowed, level + 1, limit - count, deadline,
                                 max_rows)
        found += blocks
        count += sum(len(rows) for rows in blocks)
        pending = pending[size:]
        size *= 2
    return found


def _join(problem: CompiledProblem, candidates: dict[str, np.ndarray],
          deadline: Deadline | None, max_rows: int) -> np.ndarray:
    """The groupings of ``problem`` with the groups' candidates as given, sorted."""
    groups = problem.groups
    pairs = problem.relations
    sets = problem.pair_sets
    rows = np.zeros((1, 0), dtype=np.int64)
    for level, group in enumerate(groups):
        if deadline is not None:
            deadline.check()
        links = _links(pairs, groups[:level], group)
        extension = None
        # List from the link that allows fewest pairs; check the others.
        ranked = sorted(links, key=lambda link: _listing_rank(link, sets))
        for k, link in enumerate(ranked):
            extension = _extension(link, rows, candidates[group], sets, max_rows)
            if extension is not None:
                ranked.pop(k)
                break
        if extension is None:
            if rows.shape[0] * candidates[group].size > max_rows:
                raise Undecided
            which = np.repeat(np.arange(rows.shape[0]), candidates[group].size)
            new = np.tile(candidates[group], rows.shape[0])
        else:
            which, new = extension
        keep = np.ones(which.size, dtype=bool)
        for link in ranked:
            keep &= _allows(link, rows[which], new, sets)
        rows = np.column_stack([rows[which[keep]], new[keep]])
        if rows.shape[0] == 0:
            break
    if rows.shape[1] < len(groups):
        return np.zeros((0, len(groups)), dtype=np.int64)
    return rows[np.lexsort(rows.T[::-1])] if rows.size else rows


def _listing_rank(link: tuple[Relation, int, bool], sets: dict[str, PairSet]) -> int:
    """Which link to list an extension from: same object first, then spatial (listed
    pairs), then key intervals."""
    constraint = link[0]
    if constraint.identity == "same":
        return 0
    pairs = sets.get(constraint.id)
    if isinstance(pairs, SparsePairs):
        return 1
    if isinstance(pairs, KeyIntervals):
        return 2
    return 3

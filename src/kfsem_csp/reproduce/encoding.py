"""Compilation pass 4: the CP-SAT models, a search model and a guarded one.

One integer variable per object-selecting group, over scene-object indices (objects
sorted by id), its domain the candidates pruning left. The search model holds one
constraint per relation (:mod:`.relations`: all the pair constraints between two groups,
taken together) and no literal. In the guarded model every learned constraint is one
CP-SAT constraint enforced by its own literal, so that a core of literals maps straight
back to the model's constraints, and each relation of several constraints is also added
whole, enforced by all their literals, so that CP-SAT propagates the conjunction while
they hold. Real numbers never reach the solver:

* a domain hands over the objects its mask allows, as an auxiliary over them equal to
  ``x``;
* a pair constraint or relation with few allowed pairs (spatial relations; any kind when few pairs
  remain among the candidates) hands them over listed, as an auxiliary over the flat
  pair indices ``N*x_a + x_b`` (measured faster than tables or domain constraints on the
  expression);
* one with many (equal values, linear relations and orderings of many objects:
  :class:`~kfsem_csp.pair_sets.KeyIntervals`) hands over O(N) integers instead: the
  target's key and the source's bounds, each an element over the scene's objects, and
  ``low <= key <= high`` (``key == bound`` for equality) under the literal.

Groups that must differ get ``!=`` and, for propagation, a redundant all-different over
each clique of them (in the guarded model enforced by all of that clique's literals).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np

from ..deadline import Deadline
from ..errors import ProblemTooLargeError
from ..model.constraints import Constraint, ObjectConstraint, PairConstraint
from ..pair_sets import KeyIntervals, PairSet
from .masks import MaskCache
from .relations import Relation, cliques, relations_of
from .scene_typing import SceneColumns

if TYPE_CHECKING:  # ortools (and the pandas it loads) only once a CP-SAT model is built
    from ortools.sat.python import cp_model
    from ortools.sat.python.cp_model import CpModel
    from ortools.sat.python.cp_model_helper import IntVar

__all__ = ["Guard", "CompiledProblem", "encode", "MAX_ALLOWED_PAIRS", "LISTED_PAIRS"]

#: Largest number of allowed pairs handed to CP-SAT listed, for one constraint.
MAX_ALLOWED_PAIRS = 30_000_000
#: Key intervals are handed over as listed pairs while they allow at most this many pairs:
#: listed pairs propagate best, but grow as N^2; element constraints stay O(N) but, with
#: presolve off, load slowly in CP-SAT (seconds at 10,000 objects).
LISTED_PAIRS = 2_000_000


@dataclass(frozen=True, eq=False)
class Guard:
    """A compiled constraint: the model's constraint and its literal."""

    constraint: Constraint
    literal: IntVar


@dataclass(frozen=True, eq=False)
class CompiledProblem:
    """One task model's constraints over one scene: domains, relations, CP-SAT models.

    ``relations`` are the pair constraints taken together per pair of groups
    (:mod:`.relations`), and ``pair_sets`` their pair sets by relation id: what the
    searches and the unguarded CP-SAT model (:attr:`search_model`) see. The guarded
    model (:attr:`cp_model`: one literal per constraint, for cores) is built on first
    use, as is the search model: a search that propagation decides never needs either.
    """

    groups: tuple[str, ...]
    candidates: dict[str, np.ndarray]  # group -> object indices its domain allows
    columns: SceneColumns
    constraints: tuple[Constraint, ...]
    relations: tuple[Relation, ...]
    pair_sets: dict[str, PairSet]  # relation id -> the pairs its members allow together
    pruned_by: frozenset[str]  # ids of the constraints that cut the domains
    _build: Callable[[], tuple[cp_model.CpModel, dict[str, IntVar], tuple[Guard, ...]]] = \
        field(repr=False)
    _build_search: Callable[[], tuple[cp_model.CpModel, dict[str, IntVar]]] = field(repr=False)

    @functools.cached_property
    def _built(self) -> tuple[cp_model.CpModel, dict[str, IntVar], tuple[Guard, ...]]:
        return self._build()

    @property
    def cp_model(self) -> cp_model.CpModel:
        """Every constraint enforced by its own literal (free: the caller fixes or assumes
        them), each relation of several also as one constraint enforced by all of theirs."""
        return self._built[0]

    @property
    def variables(self) -> dict[str, IntVar]:
        return self._built[1]

    @property
    def guards(self) -> tuple[Guard, ...]:
        return self._built[2]

    @property
    def literals(self) -> list[IntVar]:
        return [guard.literal for guard in self.guards]

    @functools.cached_property
    def search_model(self) -> tuple[CpModel, dict[str, IntVar]]:
        """The relations and the all-different, with no literals: what CP-SAT searches."""
        return self._build_search()


def _domain(values: np.ndarray) -> cp_model.Domain:
    """A CP-SAT domain from sorted integers, as runs of consecutive values."""
    from ortools.sat.python import cp_model

    values = np.asarray(values, dtype=np.int64)
    if values.size == 0:
        return cp_model.Domain.from_values([])
    breaks = np.flatnonzero(np.diff(values) != 1)
    starts = np.concatenate([[values[0]], values[breaks + 1]])
    ends = np.concatenate([values[breaks], [values[-1]]])
    return cp_model.Domain.from_flat_intervals(np.column_stack([starts, ends]).ravel().tolist())


class _Encoder:
    """Builds one CP-SAT model; pair constraints choose their encoding through it.

    ``enforced``: the literals the constraint being added is enforced by (none: always).
    """

    def __init__(self, groups: tuple[str, ...], candidates: dict[str, np.ndarray],
                 masks: MaskCache, into: cp_model.CpModel | None = None,
                 prefix: str = "") -> None:
        from ortools.sat.python import cp_model

        self.problem = into if into is not None else cp_model.CpModel()
        self.prefix = prefix
        self.variables = {g: self.problem.new_int_var_from_domain(_domain(candidates[g]),
                                                                  prefix + g)
                          for g in groups}
        self._candidates, self._masks = candidates, masks
        self._distinct: dict[str, set[str]] = {g: set() for g in groups}
        self._distinct_literals: dict[frozenset[str], list[IntVar]] = {}
        self._elements: dict[tuple[str, str], IntVar] = {}

    def allow_objects(self, constraint: ObjectConstraint, literal: IntVar) -> None:
        self._allowed(self.variables[constraint.group],
                      np.flatnonzero(self._masks.unary(constraint)), constraint.id, [literal])

    def allow_pairs(self, constraint: PairConstraint, literal: IntVar) -> None:
        """``literal =>`` the pairs the constraint's own pair set allows."""
        rows, cols = (self._candidates[g] for g in constraint.groups)
        self.allow_set(constraint, self._masks.pair_set(constraint, rows, cols), [literal])

    def allow_set(self, which: PairConstraint | Relation, pairs: PairSet,
                  enforced: Sequence[IntVar]) -> None:
        """The pairs a pair set allows between ``which``'s groups: listed when few, else as
        key intervals."""
        rows, cols = (self._candidates[g] for g in which.groups)
        if (isinstance(pairs, KeyIntervals) and rows.size and cols.size
                and pairs.count(rows, cols) > LISTED_PAIRS):
            self._within_intervals(which.groups, pairs, enforced)
            return
        scene = self._masks.columns.scene
        a_objects, b_objects = pairs.pairs(rows, cols)
        count = a_objects.size
        if count > MAX_ALLOWED_PAIRS:
            raise ProblemTooLargeError(
                f"scene '{scene.source or '<memory>'}': constraint '{which.id}' allows "
                f"{count:,} object pairs (more than {MAX_ALLOWED_PAIRS:,}), too many to hand "
                "to the solver; crop the scene to the objects the robot can reach, or remove "
                "objects that cannot be the task's")
        n = scene.n_objects
        allowed = a_objects * n + b_objects  # sorted: pairs come by source, then target
        a, b = (self.variables[g] for g in which.groups)
        self._allowed(n * a + b, allowed, which.id, enforced)

    def _within_intervals(self, groups: tuple[str, ...], pairs: KeyIntervals,
                          enforced: Sequence[IntVar]) -> None:
        """``enforced => low[x_a] <= key[x_b] <= high[x_a]``, through element constraints."""
        source, target = groups
        key = self._element(target, pairs.key, pairs.key_name)
        if pairs.low is pairs.high:
            _enforce(self.problem.add(key == self._element(source, pairs.low, pairs.bound_name)),
                     enforced)
            return
        low = self._element(source, pairs.low, pairs.bound_name + ":low")
        high = self._element(source, pairs.high, pairs.bound_name + ":high")
        _enforce(self.problem.add(low <= key), enforced)
        _enforce(self.problem.add(key <= high), enforced)

    def _element(self, group: str, values: np.ndarray, name: str) -> IntVar:
        """A variable equal to ``values[x_group]``, one per group and array name."""
        if (group, name) not in self._elements:
            candidates = self._candidates[group]
            taken = values[:int(candidates[-1]) + 1]  # x never exceeds its last candidate
            variable = self.problem.new_int_var_from_domain(
                _domain(np.unique(taken[candidates])), f"{self.prefix}{name}[{group}]")
            self.problem.add_element(self.variables[group], taken.tolist(), variable)
            self._elements[group, name] = variable
        return self._elements[group, name]

    def same_object(self, constraint: PairConstraint, literal: IntVar | None) -> None:
        a, b = (self.variables[g] for g in constraint.groups)
        _enforce(self.problem.add(a == b), _literals(literal))

    def different_objects(self, constraint: PairConstraint, literal: IntVar | None) -> None:
        a, b = constraint.groups
        _enforce(self.problem.add(self.variables[a] != self.variables[b]), _literals(literal))
        self._distinct[a].add(b)
        self._distinct[b].add(a)
        self._distinct_literals[frozenset((a, b))] = _literals(literal)

    def _allowed(self, expression, allowed: np.ndarray, name: str,
                 enforced: Sequence[IntVar]) -> None:
        """``enforced => expression in allowed``, as ``aux == expression`` with aux over allowed.

        The auxiliary is determined by the group variables whenever the literal is
        true, so enumeration never repeats a grouping; a domain constraint on the
        expression itself was measured 100 to 1,000 times slower on scattered domains.
        """
        if allowed.size == 0:  # nothing allowed: the constraint can only be switched off
            self.problem.add_bool_or([literal.Not() for literal in enforced])
            return
        aux = self.problem.new_int_var_from_domain(_domain(allowed),
                                                   f"{self.prefix}allowed:{name}")
        _enforce(self.problem.add(aux == expression), enforced)

    def add_all_different(self) -> None:
        """A redundant all-different over each clique of 3+ groups that must differ."""
        for members in cliques(self._distinct, list(self.variables)):
            if len(members) < 3:
                continue  # a pair is its own != already
            literals = [literal for p in combinations(members, 2)
                        for literal in self._distinct_literals[frozenset(p)]]
            _enforce(self.problem.add_all_different([self.variables[g] for g in members]),
                     literals)


def _literals(literal: IntVar | None) -> list[IntVar]:
    return [] if literal is None else [literal]


def _enforce(constraint: cp_model.Constraint, enforced: Sequence[IntVar]) -> None:
    """Enforce a CP-SAT constraint by the literals (none: always)."""
    if enforced:
        constraint.only_enforce_if(list(enforced))


def encode(groups: tuple[str, ...], constraints: Sequence[Constraint],
           candidates: dict[str, np.ndarray], masks: MaskCache,
           deadline: Deadline | None = None, *,
           pruned_by: frozenset[str] = frozenset(), into: cp_model.CpModel | None = None,
           prefix: str = "") -> CompiledProblem:
    """The CP-SAT encoding of constraints over groups whose domains are ``candidates``.

    ``candidates`` must not drop an object any grouping of ``constraints`` uses
    (:func:`~kfsem_csp.reproduce.pruning.propagate` gives such domains). ``into``: add
    the guarded model's variables and constraints to this model (one copy of the task
    among several, their names starting with ``prefix``) instead of a new one.
    """
    for constraint in constraints:
        if not isinstance(constraint, (ObjectConstraint, PairConstraint)):
            raise TypeError(f"constraint '{constraint.id}' is neither an ObjectConstraint nor "
                            "a PairConstraint")
    relations = relations_of(constraints)
    pair_sets = {}
    for relation in relations:
        if deadline is not None:
            deadline.check()
        if relation.has_pair_set:
            rows, cols = (candidates[g] for g in relation.groups)
            pair_sets[relation.id] = masks.pair_set(relation, rows, cols)

    def build() -> tuple[cp_model.CpModel, dict[str, IntVar], tuple[Guard, ...]]:
        encoder = _Encoder(groups, candidates, masks, into, prefix)
        guards = {}
        for constraint in constraints:
            if deadline is not None:
                deadline.check()
            literal = encoder.problem.new_bool_var(prefix + constraint.id)
            if isinstance(constraint, ObjectConstraint):
                encoder.allow_objects(constraint, literal)
            else:
                assert isinstance(constraint, PairConstraint)
                constraint.encode(encoder, literal)
            guards[constraint.id] = Guard(constraint, literal)
        for relation in relations:  # together, enforced by all their literals: propagates
            if len(relation.members) > 1:
                encoder.allow_set(relation, pair_sets[relation.id],
                                  [guards[i].literal for i in relation.ids])
        encoder.add_all_different()
        return encoder.problem, encoder.variables, tuple(guards.values())

    def build_search() -> tuple[cp_model.CpModel, dict[str, IntVar]]:
        encoder = _Encoder(groups, candidates, masks, prefix=prefix)
        for relation in relations:
            if deadline is not None:
                deadline.check()
            if relation.has_pair_set:
                encoder.allow_set(relation, pair_sets[relation.id], [])
            else:  # an identity encodes itself, here enforced always
                relation.members[0].encode(encoder, None)
        encoder.add_all_different()
        return encoder.problem, encoder.variables

    # An element constraint over 20,000 objects is one CP-SAT call: left behind at the deadline.
    bounded = build if deadline is None else functools.partial(deadline.within, build)
    bounded_search = (build_search if deadline is None
                      else functools.partial(deadline.within, build_search))
    problem = CompiledProblem(groups, candidates, masks.columns, tuple(constraints), relations,
                              pair_sets, pruned_by, bounded, bounded_search)
    if into is not None:
        problem.cp_model  # noqa: B018  (built now, into the caller's model)
    return problem

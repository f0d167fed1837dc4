"""Compilation pass 4: the CP-SAT model, one guarded constraint per learned constraint.

One integer variable per object-selecting group, over scene-object indices (objects
sorted by id), its domain the candidates pruning left. Every learned constraint becomes
one CP-SAT constraint enforced by its own literal, so that a core of literals maps
straight back to the model's constraints. Real numbers never reach the solver:

* a domain hands over the objects its mask allows, as an auxiliary over them equal to
  ``x``;
* a pair constraint with few allowed pairs (spatial relations; any kind when few pairs
  remain among the candidates) hands them over listed, as an auxiliary over the flat
  pair indices ``N*x_a + x_b`` (measured faster than tables or domain constraints on the
  expression);
* one with many (equal values, linear relations and orderings of many objects:
  :class:`~kfsem_csp.pair_sets.KeyIntervals`) hands over O(N) integers instead: the
  target's key and the source's bounds, each an element over the scene's objects, and
  ``low <= key <= high`` (``key == bound`` for equality) under the literal.

Groups that must differ get guarded ``!=`` and, for propagation, a redundant
all-different over each clique of them, enforced by all of that clique's literals.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from ..deadline import Deadline
from ..errors import ProblemTooLargeError
from ..model.constraints import Constraint, ObjectConstraint, PairConstraint
from ..pair_sets import KeyIntervals, PairSet
from .masks import MaskCache
from .scene_typing import SceneColumns

if TYPE_CHECKING:  # ortools (and the pandas it loads) only once a CP-SAT model is built
    from ortools.sat.python import cp_model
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
    """A compiled constraint: the model's constraint, its literal and, for a pair
    constraint with a pair set, which object pairs it allows."""

    constraint: Constraint
    literal: IntVar
    pairs: PairSet | None


@dataclass(frozen=True, eq=False)
class CompiledProblem:
    """One task model's constraints over one scene: domains, pair sets and a CP-SAT model.

    The CP-SAT model is built on first use: a search that propagation decides
    (:mod:`.propagation_search`) never needs it.
    """

    groups: tuple[str, ...]
    candidates: dict[str, np.ndarray]  # group -> object indices its domain allows
    columns: SceneColumns
    constraints: tuple[Constraint, ...]
    pair_sets: dict[str, PairSet]  # pair constraint id -> the pairs it allows
    pruned_by: frozenset[str]  # ids of the constraints that cut the domains
    _build: Callable[[], tuple[cp_model.CpModel, dict[str, IntVar], tuple[Guard, ...]]] = \
        field(repr=False)

    @functools.cached_property
    def _built(self) -> tuple[cp_model.CpModel, dict[str, IntVar], tuple[Guard, ...]]:
        return self._build()

    @property
    def cp_model(self) -> cp_model.CpModel:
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
    """Builds one CP-SAT model; pair constraints choose their encoding through it."""

    def __init__(self, groups: tuple[str, ...], candidates: dict[str, np.ndarray],
                 masks: MaskCache, pair_sets: dict[str, PairSet],
                 into: cp_model.CpModel | None = None, prefix: str = "") -> None:
        from ortools.sat.python import cp_model

        self.problem = into if into is not None else cp_model.CpModel()
        self.prefix = prefix
        self.variables = {g: self.problem.new_int_var_from_domain(_domain(candidates[g]),
                                                                  prefix + g)
                          for g in groups}
        self._candidates, self._masks, self._pair_sets = candidates, masks, pair_sets
        self._distinct = nx.Graph()
        self._distinct_literals: dict[frozenset[str], IntVar] = {}
        self._elements: dict[tuple[str, str], IntVar] = {}
        self.pairs: PairSet | None = None  # the last constraint's pair set, for its guard

    def allow_objects(self, constraint: ObjectConstraint, literal: IntVar) -> None:
        self._allowed(self.variables[constraint.group],
                      np.flatnonzero(self._masks.unary(constraint)), constraint.id, literal)

    def allow_pairs(self, constraint: PairConstraint, literal: IntVar) -> None:
        """The pairs its pair set allows: listed when few, else as key intervals."""
        rows, cols = (self._candidates[g] for g in constraint.groups)
        self.pairs = pairs = self._pair_sets[constraint.id]
        if (isinstance(pairs, KeyIntervals) and rows.size and cols.size
                and pairs.count(rows, cols) > LISTED_PAIRS):
            self._within_intervals(constraint, pairs, literal)
            return
        scene = self._masks.columns.scene
        a_objects, b_objects = pairs.pairs(rows, cols)
        count = a_objects.size
        if count > MAX_ALLOWED_PAIRS:
            raise ProblemTooLargeError(
                f"scene '{scene.source or '<memory>'}': constraint '{constraint.id}' allows "
                f"{count:,} object pairs (more than {MAX_ALLOWED_PAIRS:,}), too many to hand "
                "to the solver; crop the scene to the objects the robot can reach, or remove "
                "objects that cannot be the task's")
        n = scene.n_objects
        allowed = a_objects * n + b_objects  # sorted: pairs come by source, then target
        a, b = (self.variables[g] for g in constraint.groups)
        self._allowed(n * a + b, allowed, constraint.id, literal)

    def _within_intervals(self, constraint: PairConstraint, pairs: KeyIntervals,
                          literal: IntVar) -> None:
        """``literal => low[x_a] <= key[x_b] <= high[x_a]``, through element constraints."""
        source, target = constraint.groups
        key = self._element(target, pairs.key, pairs.key_name)
        if pairs.low is pairs.high:
            self.problem.add(key == self._element(source, pairs.low, pairs.bound_name)
                             ).only_enforce_if(literal)
            return
        low = self._element(source, pairs.low, pairs.bound_name + ":low")
        high = self._element(source, pairs.high, pairs.bound_name + ":high")
        self.problem.add(low <= key).only_enforce_if(literal)
        self.problem.add(key <= high).only_enforce_if(literal)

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

    def same_object(self, constraint: PairConstraint, literal: IntVar) -> None:
        a, b = (self.variables[g] for g in constraint.groups)
        self.problem.add(a == b).only_enforce_if(literal)

    def different_objects(self, constraint: PairConstraint, literal: IntVar) -> None:
        a, b = constraint.groups
        self.problem.add(self.variables[a] != self.variables[b]).only_enforce_if(literal)
        self._distinct.add_edge(a, b)
        self._distinct_literals[frozenset((a, b))] = literal

    def _allowed(self, expression, allowed: np.ndarray, name: str, literal: IntVar) -> None:
        """``literal => expression in allowed``, as ``aux == expression`` with aux over allowed.

        The auxiliary is determined by the group variables whenever the literal is
        true, so enumeration never repeats a grouping; a domain constraint on the
        expression itself was measured 100 to 1,000 times slower on scattered domains.
        """
        if allowed.size == 0:  # nothing allowed: the constraint can only be switched off
            self.problem.add_bool_or([literal.Not()])
            return
        aux = self.problem.new_int_var_from_domain(_domain(allowed),
                                                   f"{self.prefix}allowed:{name}")
        self.problem.add(aux == expression).only_enforce_if(literal)

    def add_all_different(self) -> None:
        """A redundant all-different over each clique of 3+ groups that must differ."""
        order = list(self.variables)
        cliques = sorted((sorted(c, key=order.index) for c in nx.find_cliques(self._distinct)),
                         key=lambda c: [order.index(g) for g in c])
        for members in cliques:
            if len(members) < 3:
                continue  # a pair is its own != already
            literals = [self._distinct_literals[frozenset(p)] for p in combinations(members, 2)]
            self.problem.add_all_different([self.variables[g] for g in members]
                                           ).only_enforce_if(literals)


def encode(groups: tuple[str, ...], constraints: Sequence[Constraint],
           candidates: dict[str, np.ndarray], masks: MaskCache,
           deadline: Deadline | None = None, *,
           pruned_by: frozenset[str] = frozenset(), into: cp_model.CpModel | None = None,
           prefix: str = "") -> CompiledProblem:
    """The CP-SAT encoding of constraints over groups whose domains are ``candidates``.

    ``candidates`` must not drop an object any grouping of ``constraints`` uses
    (:func:`~kfsem_csp.reproduce.pruning.propagate` gives such domains). ``into``: add
    the variables and constraints to this model (one copy of the task among several,
    their names starting with ``prefix``) instead of a new one.
    """
    pair_sets = {}
    for constraint in constraints:
        if deadline is not None:
            deadline.check()
        if not isinstance(constraint, (ObjectConstraint, PairConstraint)):
            raise TypeError(f"constraint '{constraint.id}' is neither an ObjectConstraint nor "
                            "a PairConstraint")
        if isinstance(constraint, PairConstraint) and constraint.has_pair_set:
            rows, cols = (candidates[g] for g in constraint.groups)
            pair_sets[constraint.id] = masks.pair_set(constraint, rows, cols)

    def build() -> tuple[cp_model.CpModel, dict[str, IntVar], tuple[Guard, ...]]:
        encoder = _Encoder(groups, candidates, masks, pair_sets, into, prefix)
        guards = []
        for constraint in constraints:
            if deadline is not None:
                deadline.check()
            literal = encoder.problem.new_bool_var(prefix + constraint.id)
            encoder.pairs = None
            if isinstance(constraint, ObjectConstraint):
                encoder.allow_objects(constraint, literal)
            else:
                assert isinstance(constraint, PairConstraint)
                constraint.encode(encoder, literal)
            guards.append(Guard(constraint, literal, encoder.pairs))
        encoder.add_all_different()
        return encoder.problem, encoder.variables, tuple(guards)

    # An element constraint over 20,000 objects is one CP-SAT call: left behind at the deadline.
    bounded = build if deadline is None else functools.partial(deadline.within, build)
    problem = CompiledProblem(groups, candidates, masks.columns, tuple(constraints), pair_sets,
                              pruned_by, bounded)
    if into is not None:
        problem.cp_model  # noqa: B018  (built now, into the caller's model)
    return problem

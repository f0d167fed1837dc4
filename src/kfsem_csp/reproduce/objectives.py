"""What a grouping costs: the objectives a robot chooses among valid groupings by.

An objective is one term or a sequence of terms, summed:

* :class:`Travel`: the end-effector's path from a start position through every target, in
  keyframe order (metres);
* :class:`BaseDistance`: how far the objects the robot handles lie from its base (metres);
* :class:`NotInGoal`: a penalty for each grasped object that already stands in the relation
  its release would put it in (an apple already in the bin);
* :class:`Weights`: the operator's own costs per object id or attribute value.

Every term is in metres (a weight is "worth this much travel"). CP-SAT's objective is
integral, so each term's cost of one group, or one pair of consecutive groups, is rounded
to whole multiples of :data:`RESOLUTION` before it is summed; ties between groupings of
equal cost are broken by the documented lexicographic order (groups in model order,
objects in id order). This module only computes costs (numpy); the solver sees them in
:mod:`.optimizing`.
"""

from __future__ import annotations

import functools
import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ObjectiveError
from ..geometry import RELATIONS, boxes_of, relation_pairs_in
from ..model.task_model import TaskModel
from ..pair_sets import SparsePairs
from ..quaternions import apply
from ..records import Scene, point, read_as, read_fields

__all__ = ["RESOLUTION", "MAX_COST_METRES", "Travel", "BaseDistance", "NotInGoal", "Weights", "Objective",
           "CostTable", "PairCost", "cost_table", "ObjectiveError"]

#: Metres per integer cost unit (0.1 mm): costs are rounded to this before they are summed.
RESOLUTION = 1e-4
#: The most cost units one grouping may add up to, whatever its objects: sums stay exact in
#: int64 (and in CP-SAT) and as floats (2**53). An objective that could pass it is refused.
MAX_COST_UNITS = 2**53
#: :data:`MAX_COST_UNITS` in metres (about 9e11 m).
MAX_COST_METRES = MAX_COST_UNITS * RESOLUTION


def _weight(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ObjectiveError(f"{name} is {value!r}; give a finite number (metres of travel)")
    return float(value)


def _point_of(name: str) -> Callable[[Any], tuple[float, float, float]]:
    return functools.partial(point, what=name, error=ObjectiveError)


def _weight_of(name: str) -> Callable[[Any], float]:
    return functools.partial(_weight, name=name)


_MAPPINGS = "Weights takes objects={id: cost} and values={attribute: {value: cost}}"


def _object_costs(objects: Any) -> dict[str, float]:
    if not isinstance(objects, Mapping):
        raise ObjectiveError(_MAPPINGS)
    return {str(k): _weight(v, f"the weight of object {k!r}") for k, v in objects.items()}


def _value_costs(values: Any) -> dict[str, dict[Any, float]]:
    if not isinstance(values, Mapping):
        raise ObjectiveError(_MAPPINGS)
    costs_of: dict[str, dict[Any, float]] = {}
    for attribute, costs in values.items():
        if not isinstance(costs, Mapping):
            raise ObjectiveError(f"Weights.values[{attribute!r}] is {costs!r}; give "
                                 "{value: cost}")
        costs_of[str(attribute)] = {value: _weight(cost, f"the weight of {attribute} {value!r}")
                                    for value, cost in costs.items()}
    return costs_of


# Each term's fields declare how they are read (records.read_as); __post_init__ applies it.


@dataclass(frozen=True)
class Travel:
    """The end-effector's travel from ``start`` through every keyframe target, in order."""

    start: tuple[float, float, float] = read_as(_point_of("Travel.start"),
                                                default=(0.0, 0.0, 0.0))
    weight: float = read_as(_weight_of("Travel.weight"), default=1.0)

    def __post_init__(self) -> None:
        read_fields(self)


@dataclass(frozen=True)
class BaseDistance:
    """The distance from ``base`` of each object a keyframe group handles, summed."""

    base: tuple[float, float, float] = read_as(_point_of("BaseDistance.base"),
                                               default=(0.0, 0.0, 0.0))
    weight: float = read_as(_weight_of("BaseDistance.weight"), default=1.0)

    def __post_init__(self) -> None:
        read_fields(self)


@dataclass(frozen=True)
class NotInGoal:
    """``weight`` for each grasped object already in the relation its release makes.

    The relation is the one the release group's demonstrations showed most often (on,
    next to), between the object the last earlier grasp group holds and the release's
    reference object.
    """

    weight: float = read_as(_weight_of("NotInGoal.weight"), default=1.0)

    def __post_init__(self) -> None:
        read_fields(self)


@dataclass(frozen=True)
class Weights:
    """The operator's costs: per object id, and per attribute value, for every group.

    ``values`` maps an attribute to {value: cost}; an object's cost is its id's plus its
    values', counted once for each group that selects it.
    """

    objects: Mapping[str, float] = read_as(_object_costs, default_factory=dict)
    values: Mapping[str, Mapping[Any, float]] = read_as(_value_costs, default_factory=dict)

    def __post_init__(self) -> None:
        read_fields(self)


Term = Travel | BaseDistance | NotInGoal | Weights
#: One term, or several summed.
Objective = Term | Sequence[Term]


@dataclass(frozen=True)
class PairCost:
    """The cost of two groups' objects together: ``between(a, b)`` elementwise (ints).

    ``bound`` is at least ``abs(between(a, b))`` for every pair of objects.
    """

    source: str
    target: str
    between: Callable[[np.ndarray, np.ndarray], np.ndarray]
    bound: int


@dataclass(frozen=True)
class CostTable:
    """A grouping's cost as integers: a constant, per-group costs and per-pair costs."""

    constant: int
    unary: Mapping[str, np.ndarray]  # group -> (N,) int64, one cost per scene object
    pairs: tuple[PairCost, ...]
    groups: tuple[str, ...]  # model.object_groups: the columns of a grouping's row

    def of(self, rows: np.ndarray) -> np.ndarray:
        """The cost of each grouping (rows of object indices, ``groups`` order)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1, len(self.groups))
        column = {g: k for k, g in enumerate(self.groups)}
        total = np.full(len(rows), self.constant, dtype=np.int64)
        for g, costs in self.unary.items():
            total += costs[rows[:, column[g]]]
        for pair in self.pairs:
            total += pair.between(rows[:, column[pair.source]], rows[:, column[pair.target]])
        return total

    def metres(self, cost: int) -> float:
        # Divided, not multiplied by RESOLUTION: 8319 units print as 0.8319, not 0.83190000001.
        return cost / round(1 / RESOLUTION)


def _units(metres: np.ndarray | np.floating | float, weight: float, what: str) -> np.ndarray:
    """``metres * weight`` in whole cost units; refused past :data:`MAX_COST_UNITS`."""
    with np.errstate(over="ignore", invalid="ignore"):
        units = np.asarray(metres, dtype=float) * (weight / RESOLUTION)
    _check_units(float(np.abs(units).max(initial=0.0)), what)
    return np.rint(units).astype(np.int64)


def _check_units(units: float, what: str) -> None:
    # Compared as floats: a NaN or inf from overflowing coordinates fails the test too.
    if not units <= MAX_COST_UNITS:
        reached = "overflows" if not math.isfinite(units) else f"reaches {units * RESOLUTION:.3g} m"
        raise ObjectiveError(f"{what}: a grouping's cost {reached}, past the "
                             f"{MAX_COST_METRES:.3g} m that costs are counted exactly to; give "
                             "smaller weights or coordinates (costs are metres of travel)")


def _terms(objective: Objective) -> list[Term]:
    terms = [objective] if isinstance(objective, (Travel, BaseDistance, NotInGoal, Weights)) \
        else list(objective) if isinstance(objective, Sequence) else None
    if terms is None or not all(isinstance(t, (Travel, BaseDistance, NotInGoal, Weights))
                                for t in terms):
        raise ObjectiveError(f"objective is {objective!r}; give Travel, BaseDistance, "
                             "NotInGoal or Weights, or a list of them")
    return terms


class _Targets:
    """Each keyframe group's target position for every scene object (or its fixed one)."""

    def __init__(self, model: TaskModel, scene: Scene) -> None:
        self._model, self._scene = model, scene
        self._objects = set(model.object_groups)
        self._cache: dict[str, np.ndarray] = {}

    def selects(self, group: str) -> bool:
        return group in self._objects

    def fixed(self, group: str) -> np.ndarray:
        pose = self._model.group(group).pose
        assert pose is not None  # every keyframe group has one (the model file checks it)
        return np.asarray(pose.position, dtype=float)

    def of(self, group: str) -> np.ndarray:
        """(N, 3): where the end effector goes for ``group`` when it selects object k."""
        if group not in self._cache:
            scene, local = self._scene, self.fixed(group)
            if scene.n_objects == 0:
                self._cache[group] = np.zeros((0, 3))
            else:
                turned = apply(scene.orientations, local)
                self._cache[group] = scene.positions + turned
        return self._cache[group]


def cost_table(model: TaskModel, scene: Scene, objective: Objective) -> CostTable:
    """The integer costs ``objective`` gives the groupings of ``model`` in ``scene``."""
    groups = tuple(model.object_groups)
    n = scene.n_objects
    constant = 0
    unary: dict[str, np.ndarray] = {}
    pairs: list[PairCost] = []

    def add_unary(group: str, costs: np.ndarray) -> None:
        unary[group] = unary.get(group, np.zeros(n, dtype=np.int64)) + costs

    targets = _Targets(model, scene)
    handled = [g for g in model.keyframe_groups if targets.selects(g)]
    for term in _terms(objective):
        what = "Weights" if isinstance(term, Weights) else repr(term)  # (its repr: every weight)
        # Far-off coordinates overflow distances to inf, which _units then refuses by name.
        with np.errstate(over="ignore", invalid="ignore"):
            if isinstance(term, Travel):
                constant += _travel(term, what, model, targets, add_unary, pairs)
            elif isinstance(term, BaseDistance):
                base = np.asarray(term.base)
                for g in handled:
                    add_unary(g, _units(np.linalg.norm(scene.positions - base, axis=1),
                                        term.weight, what))
            elif isinstance(term, NotInGoal):
                pairs.extend(_not_in_goal(term, what, model, scene, targets))
            else:
                costs = _weights(term, scene)
                for g in groups:
                    add_unary(g, costs)
        # Each table entry fits; their sum over a grouping must fit too.
        _check_units(float(abs(constant)) + sum(float(np.abs(c).max(initial=0))
                                                for c in unary.values())
                     + sum(float(p.bound) for p in pairs), f"the objective up to {what}")
    return CostTable(constant, unary, tuple(pairs), groups)


def _travel(term: Travel, what: str, model: TaskModel, targets: _Targets,
            add_unary: Callable[[str, np.ndarray], None], pairs: list[PairCost]) -> int:
    """Adds the travel's costs; returns its constant part (legs between fixed points)."""
    constant = 0
    previous: str | None = None  # None: the start
    start = np.asarray(term.start)
    for group in model.keyframe_groups:
        here = targets.selects(group)
        there = previous is not None and targets.selects(previous)
        if previous is None or not there:
            point = start if previous is None else targets.fixed(previous)
            if here:
                add_unary(group, _units(np.linalg.norm(targets.of(group) - point, axis=1),
                                        term.weight, what))
            else:
                constant += int(_units(np.linalg.norm(targets.fixed(group) - point),
                                       term.weight, what))
        elif here:
            pairs.append(_leg(previous, group, targets, term.weight, what))
        else:
            add_unary(previous, _units(np.linalg.norm(targets.of(previous)
                                                      - targets.fixed(group), axis=1),
                                       term.weight, what))
        previous = group
    return constant


def _leg(source: str, target: str, targets: _Targets, weight: float, what: str) -> PairCost:
    start, end = targets.of(source), targets.of(target)
    both = np.concatenate([start, end])
    longest = np.linalg.norm(both.max(axis=0, initial=0.0) - both.min(axis=0, initial=0.0))
    # No leg is longer than the diagonal of the box around both groups' targets.
    bound = int(_units(longest, weight, what)) if both.size else 0

    def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _units(np.linalg.norm(start[a] - end[b], axis=1), weight, what)
    return PairCost(source, target, between, abs(bound) + 1)


def _not_in_goal(term: NotInGoal, what: str, model: TaskModel, scene: Scene,
                 targets: _Targets) -> list[PairCost]:
    found = []
    held: str | None = None
    for group in model.keyframe_groups:
        record = model.group(group)
        if record.action == "grasp":
            held = group if targets.selects(group) else None
        elif record.action == "release" and held is not None and targets.selects(group):
            relations = [r for r in record.evidence.get("relations", ()) if r in RELATIONS]
            if relations:
                counts = Counter(relations)
                relation = max(RELATIONS, key=lambda r: (counts[r], -RELATIONS.index(r)))
                penalty = int(_units(np.array(1.0), term.weight, what))
                found.append(PairCost(held, group, _already(relation, scene, model, penalty),
                                      abs(penalty)))
            held = None
    return found


def _already(relation: str, scene: Scene, model: TaskModel,
             penalty: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    config = model.config
    boxes = boxes_of(scene.positions, scene.orientations, scene.extents)  # once, not per call

    def between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        rows, cols = np.unique(a), np.unique(b)
        i, j = relation_pairs_in(relation, boxes, rows, cols, config)
        hit = SparsePairs.of(rows[i], cols[j]).contains(a, b)
        return np.where(hit, penalty, 0).astype(np.int64)
    return between


def _weights(term: Weights, scene: Scene) -> np.ndarray:
    costs = np.zeros(scene.n_objects)
    for object_id, cost in term.objects.items():
        if object_id not in scene.object_ids:
            raise ObjectiveError(f"Weights names object {object_id!r}, which scene "
                                 f"'{scene.source or '<memory>'}' does not have")
        _units(cost, 1.0, f"Weights: the weight of object {object_id!r} ({cost:g})")
        costs[scene.index_of(object_id)] += cost
    for attribute, by_value in term.values.items():
        column = scene.attributes.get(attribute, (None,) * scene.n_objects)
        for k, value in enumerate(column):
            for wanted, cost in by_value.items():
                if value is not None and type(value) is type(wanted) and value == wanted:
                    costs[k] += cost
    for attribute, by_value in term.values.items():
        for wanted, cost in by_value.items():
            _units(cost, 1.0, f"Weights: the weight of {attribute} {wanted!r} ({cost:g})")
    return _units(costs, 1.0, "Weights: an object's weights added up")
